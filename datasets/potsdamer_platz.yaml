name: potsdamer_platz
kind: panorama
title: Potsdamer Platz (outdoor, city square)
collection: polyhaven-hdri
file: potsdamer_platz_1k.hdr
url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/potsdamer_platz_1k.hdr
sha256: 7afe4c2f9700ee78c7477c53fa355463d7dda1fdede401432d6b5f9ff0a95696
size_bytes: 1540678
format: Radiance HDR, equirectangular 1024x512, linear light
licence: CC0-1.0
attribution: Poly Haven (https://polyhaven.com/a/potsdamer_platz)
homepage: https://polyhaven.com/a/potsdamer_platz
indoor: false
