name: lebombo
kind: panorama
title: Lebombo (empty apartment room)
collection: polyhaven-hdri
file: lebombo_1k.hdr
url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/lebombo_1k.hdr
sha256: a02c9615adeba91a753c3e4737c3ce7a719273df822eeaa85d24982bd43c9ecb
size_bytes: 1476953
format: Radiance HDR, equirectangular 1024x512, linear light
licence: CC0-1.0
attribution: Poly Haven (https://polyhaven.com/a/lebombo)
homepage: https://polyhaven.com/a/lebombo
indoor: true
room_box_m:
- -3.0
- 2.6
- -3.4
- 3.0
- -1.5
- 1.6
capture_height_m: 1.5
room_box_approximate: true
room_box_reasoning: 'Floor-wall edge at elevation -30.5 deg ahead (heading 0, window wall), -26 deg at heading 90,
  -24 deg at heading -90, -27 deg behind; with an assumed 1.5 m tripod height that puts the walls 2.6 / 3.0 / 3.4
  / 3.0 m away (d = h / tan(-elevation)). Ceiling edge ahead at about +32 deg: 2.6 m x tan 32 = 1.6 m above the
  camera (3.1 m room). The real room is L-shaped (kitchen pass-through behind, door recess left); the box ignores
  that.'
