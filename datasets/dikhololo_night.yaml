name: dikhololo_night
kind: panorama
title: Dikhololo Night (outdoor, night)
collection: polyhaven-hdri
file: dikhololo_night_1k.hdr
url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/dikhololo_night_1k.hdr
sha256: 6861489f983cdc0c22435b781a3487171bd25f25f9cc52c46ac402d48e08249e
size_bytes: 1745132
format: Radiance HDR, equirectangular 1024x512, linear light
licence: CC0-1.0
attribution: Poly Haven (https://polyhaven.com/a/dikhololo_night)
homepage: https://polyhaven.com/a/dikhololo_night
indoor: false
