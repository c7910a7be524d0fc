name: st_fagans_interior
kind: panorama
title: St Fagans Interior (hall with benches)
collection: polyhaven-hdri
file: st_fagans_interior_1k.hdr
url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/st_fagans_interior_1k.hdr
sha256: 8b73849c956e2d97e7a6cfacbe9396d90a84fcbd9b24327a37a6629150055cca
size_bytes: 1524050
format: Radiance HDR, equirectangular 1024x512, linear light
licence: CC0-1.0
attribution: Poly Haven (https://polyhaven.com/a/st_fagans_interior)
homepage: https://polyhaven.com/a/st_fagans_interior
indoor: true
room_box_m:
- -4.4
- 10.0
- -7.0
- 9.0
- -1.6
- 2.2
capture_height_m: 1.6
room_box_approximate: true
room_box_reasoning: 'Green wall behind meets the floor at -20 deg (4.4 m at 1.6 m height); the far wall with doors
  ahead at -8.7 deg (10 m); the reception to the left at -10 deg (9 m); the stairs to the right at -13 deg (7 m).
  Ceiling edges at +23 deg over 4.4 m and +13 deg over 10 m: about 2.2 m above the camera.'
