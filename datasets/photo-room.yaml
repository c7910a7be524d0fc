name: photo-room
kind: world
title: 'Embedded photo room: 10x10x3 m grey room with framed real photographs (scikit-image
  data) on the walls'
licence: PD/CC0 (skimage data)
attribution: scikit-image skimage/data
indoor: true
world: photo-room
download: false
size_m:
- 10.0
- 10.0
- 3.0
note: Rendered from photographs shipped inside the scikit-image wheel (skimage/data);
  nothing is downloaded.
