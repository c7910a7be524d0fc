name: jordan-pond
kind: panorama
title: Jordan Pond, Acadia National Park (Pannellum example panorama)
collection: pannellum-jordan-pond
file: examplepano.jpg
url: https://raw.githubusercontent.com/mpetroff/pannellum/master/examples/examplepano.jpg
sha256: 505a9c0093677ab7cd636584bc37672ef3eee4dda2f4f057854e762ed04ffd07
size_bytes: 2022065
format: JPEG, equirectangular 4096x2048
licence: CC-BY-SA-3.0
attribution: Matthew Petroff (pannellum examples/example-image-copying.txt)
homepage: https://pannellum.org/
indoor: false
