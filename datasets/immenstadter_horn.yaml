name: immenstadter_horn
kind: panorama
title: Immenstadter Horn (outdoor, mountain)
collection: polyhaven-hdri
file: immenstadter_horn_1k.hdr
url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/immenstadter_horn_1k.hdr
sha256: 799dd5a7b4b8db725b7d998bfa5fa7077bddb3e87e92d1ac04962309e87ee21c
size_bytes: 1720005
format: Radiance HDR, equirectangular 1024x512, linear light
licence: CC0-1.0
attribution: Poly Haven (https://polyhaven.com/a/immenstadter_horn)
homepage: https://polyhaven.com/a/immenstadter_horn
indoor: false
