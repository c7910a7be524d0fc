name: rooitou_park
kind: panorama
title: Rooitou Park (outdoor)
collection: polyhaven-hdri
file: rooitou_park_1k.hdr
url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/rooitou_park_1k.hdr
sha256: af15cb5ca49de469e2ee74fcb6622cb32b36e3f9ee95504fc762d9c3d62c5163
size_bytes: 1588504
format: Radiance HDR, equirectangular 1024x512, linear light
licence: CC0-1.0
attribution: Poly Haven (https://polyhaven.com/a/rooitou_park)
homepage: https://polyhaven.com/a/rooitou_park
indoor: false
