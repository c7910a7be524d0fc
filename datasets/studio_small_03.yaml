name: studio_small_03
kind: panorama
title: Studio Small 03 (photo studio)
collection: polyhaven-hdri
file: studio_small_03_1k.hdr
url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/studio_small_03_1k.hdr
sha256: 29267a4aa8c10de26cae758e4e3c4daadde88673798666ad657724bab7224a35
size_bytes: 1680234
format: Radiance HDR, equirectangular 1024x512, linear light
licence: CC0-1.0
attribution: Poly Haven (https://polyhaven.com/a/studio_small_03)
homepage: https://polyhaven.com/a/studio_small_03
indoor: true
room_box_m:
- -1.7
- 1.5
- -1.7
- 1.6
- -1.5
- 1.7
capture_height_m: 1.5
room_box_approximate: true
room_box_reasoning: 'Black curtains ahead, right and behind reach the floor at -42 to -46 deg: 1.5-1.7 m away at
  1.5 m height; the white cyclorama to the left curves into the floor at about -43 deg (1.6 m). Lighting rails at
  +40..+50 deg over 1.6 m: ceiling about 1.7 m above the camera. A small studio, 3.2 x 3.3 m.'
