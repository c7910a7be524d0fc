name: kiara_1_dawn
kind: panorama
title: Kiara 1 Dawn (outdoor)
collection: polyhaven-hdri
file: kiara_1_dawn_1k.hdr
url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/kiara_1_dawn_1k.hdr
sha256: ee70fb8c8fb3e34566802191d83b299e179ecc392b97639e6c750f66e161c8e2
size_bytes: 1475077
format: Radiance HDR, equirectangular 1024x512, linear light
licence: CC0-1.0
attribution: Poly Haven (https://polyhaven.com/a/kiara_1_dawn)
homepage: https://polyhaven.com/a/kiara_1_dawn
indoor: false
