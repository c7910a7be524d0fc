name: adams_place_bridge
kind: panorama
title: Adams Place Bridge (glazed footbridge)
collection: polyhaven-hdri
file: adams_place_bridge_1k.hdr
url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/adams_place_bridge_1k.hdr
sha256: e22680cba60d72572eb6dd4e3506121d25baa0c5d0b341e2d42f7c9e2c76d095
size_bytes: 1603137
format: Radiance HDR, equirectangular 1024x512, linear light
licence: CC0-1.0
attribution: Poly Haven (https://polyhaven.com/a/adams_place_bridge)
homepage: https://polyhaven.com/a/adams_place_bridge
indoor: true
room_box_m:
- -6.0
- 6.0
- -6.0
- 6.0
- -1.6
- 1.6
capture_height_m: 1.6
room_box_approximate: true
room_box_reasoning: A glazed footbridge whose axis runs diagonally in the panorama (vanishing points at headings
  -45 and 135 deg), so no axis-aligned box fits well. The glass sides meet the floor at -20..-22 deg (about 4 m
  across at 1.6 m height, i.e. 4 m measured perpendicular to the axis); the axis-aligned box here is a compromise
  of 6 m each way and 1.6 m above the camera (side wall tops at +20 deg over 4.4 m). box_yaw_deg / room_box_rotated_m
  give the better-fitting box in a frame whose +x points along heading -45 deg, for worlds that can rotate it.
box_yaw_deg: -45.0
room_box_rotated_m:
- -30.0
- 30.0
- -4.0
- 4.0
- -1.6
- 1.6
