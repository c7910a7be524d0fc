name: empty_warehouse_01
kind: panorama
title: Empty Warehouse 01 (large empty hall, strip lights)
collection: polyhaven-hdri
file: empty_warehouse_01_1k.hdr
url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/empty_warehouse_01_1k.hdr
sha256: 9b3d611cadc32c3a0c7e084ce5611c0650293881c4a041e7fa13748fe0dc6451
size_bytes: 1672140
format: Radiance HDR, equirectangular 1024x512, linear light
licence: CC0-1.0
attribution: Poly Haven (https://polyhaven.com/a/empty_warehouse_01)
homepage: https://polyhaven.com/a/empty_warehouse_01
indoor: true
room_box_m:
- -9.0
- 22.0
- -20.0
- 9.0
- -1.6
- 4.8
capture_height_m: 1.6
room_box_approximate: true
room_box_reasoning: 'Metal side wall behind and to the left meets the floor at about -10 deg: 1.6 m / tan 10 deg
  = 9 m. The yellow end wall ahead-right meets the floor at about -4 deg (about 22 m); the pillared hall to the
  right runs further (taken as 20 m). Wall tops at about +28 deg at 9 m: 4.8 m above the camera (6.4 m hall).'
