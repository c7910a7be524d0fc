name: venice_sunset
kind: panorama
title: Venice Sunset (outdoor)
collection: polyhaven-hdri
file: venice_sunset_1k.hdr
url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/venice_sunset_1k.hdr
sha256: 0e72ed46b5316cb5fb67fc81ff85b024a09146fd89ef3811a8d2299647ada118
size_bytes: 1397783
format: Radiance HDR, equirectangular 1024x512, linear light
licence: CC0-1.0
attribution: Poly Haven (https://polyhaven.com/a/venice_sunset)
homepage: https://polyhaven.com/a/venice_sunset
indoor: false
