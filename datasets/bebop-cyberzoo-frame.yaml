name: bebop-cyberzoo-frame
kind: image
title: One Parrot Bebop frame inside the TU Delft Cyberzoo flight arena (PNG, 240x520)
collection: bebop-cyberzoo
file: cyberzoo.png
url: https://raw.githubusercontent.com/Huizerd/AE4317_Autonomous_Flight_of_MAVs/03a3a2e7cdf390c720c485f8909f3123dc93331f/ground_color/cyberzoo.png
sha256: ca1117cf65480667adec255eb650691365ce85d46ac3e0cae373c5dbbbcfbf4f
size_bytes: 56921
format: PNG, 240x520 RGB
licence: MIT
attribution: Jesse (Huizerd), AE4317 Autonomous Flight of MAVs course repository (LICENSE, MIT, 2018)
homepage: https://github.com/Huizerd/AE4317_Autonomous_Flight_of_MAVs
indoor: true
