name: forest_slope
kind: panorama
title: Forest Slope (outdoor)
collection: polyhaven-hdri
file: forest_slope_1k.hdr
url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/forest_slope_1k.hdr
sha256: 926a6bb81897919b2924f42407162b8d54be91eab2da3fe7fe19daf308cfa09a
size_bytes: 1911073
format: Radiance HDR, equirectangular 1024x512, linear light
licence: CC0-1.0
attribution: Poly Haven (https://polyhaven.com/a/forest_slope)
homepage: https://polyhaven.com/a/forest_slope
indoor: false
