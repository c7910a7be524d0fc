name: bebop-movinghand
kind: video
title: Parrot Bebop front camera, indoor office, a hand moving in front of the camera (Motion-JPEG AVI)
collection: bebop-cyberzoo
file: Bebop_color_movinghand.avi
url: https://raw.githubusercontent.com/Huizerd/AE4317_Autonomous_Flight_of_MAVs/03a3a2e7cdf390c720c485f8909f3123dc93331f/opencv_tryout/Bebop_color_movinghand.avi
sha256: dfd0625af33e192528ef1422bf2c3c38d55556b75327d8cd52eff0283f913427
size_bytes: 599660
format: Motion-JPEG AVI, 97 frames, 17.64 fps, 240x520 (stored rotated 90 deg, portrait)
licence: MIT
attribution: Jesse (Huizerd), AE4317 Autonomous Flight of MAVs course repository (LICENSE, MIT, 2018)
homepage: https://github.com/Huizerd/AE4317_Autonomous_Flight_of_MAVs
indoor: true
