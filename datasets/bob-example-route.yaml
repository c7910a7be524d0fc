name: bob-example-route
kind: bob-database
title: BoB robotics example image database example_route (rendered ant world, 720x150)
collection: bob-example-databases
file: example_route
licence: GPL-2.0
attribution: BrainsOnBoard/bob_robotics (docs_source/example_image_databases)
homepage: https://github.com/BrainsOnBoard/bob_robotics
indoor: false
files:
- file: example_route/database_entries.csv
  url: https://raw.githubusercontent.com/BrainsOnBoard/bob_robotics/master/docs_source/example_image_databases/example_route/database_entries.csv
  sha256: 7855f1a6a83153f7a37f78ee94cf393d8274a7b16b717379419de6ce3fd96053
  size_bytes: 187
- file: example_route/database_metadata.yaml
  url: https://raw.githubusercontent.com/BrainsOnBoard/bob_robotics/master/docs_source/example_image_databases/example_route/database_metadata.yaml
  sha256: c9ef3d27ed6dd7af22642aac2dcdc5c3fa68f8e3f29e573c3641d365c139ac72
  size_bytes: 192
- file: example_route/image_00000.png
  url: https://raw.githubusercontent.com/BrainsOnBoard/bob_robotics/master/docs_source/example_image_databases/example_route/image_00000.png
  sha256: 14260343b10623282985a6ef5e11d1012c30367676696fc874fea398108b39d6
  size_bytes: 18650
- file: example_route/image_00001.png
  url: https://raw.githubusercontent.com/BrainsOnBoard/bob_robotics/master/docs_source/example_image_databases/example_route/image_00001.png
  sha256: c0f785fbcc053d5b7ce24a23fd86826fc277620105229a4a95a8a38e90e74e12
  size_bytes: 18629
- file: example_route/image_00002.png
  url: https://raw.githubusercontent.com/BrainsOnBoard/bob_robotics/master/docs_source/example_image_databases/example_route/image_00002.png
  sha256: 41f73e7f785833280c346378abba7e75980efdf782258f5f56e22d734ac041e5
  size_bytes: 18799
