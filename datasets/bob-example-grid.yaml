name: bob-example-grid
kind: bob-database
title: BoB robotics example image database example_grid (rendered ant world, 720x150)
collection: bob-example-databases
file: example_grid
licence: GPL-2.0
attribution: BrainsOnBoard/bob_robotics (docs_source/example_image_databases)
homepage: https://github.com/BrainsOnBoard/bob_robotics
indoor: false
files:
- file: example_grid/database_entries.csv
  url: https://raw.githubusercontent.com/BrainsOnBoard/bob_robotics/master/docs_source/example_image_databases/example_grid/database_entries.csv
  sha256: 71aa7bca2bab6f76690f4561efc33cab644b5d9d1ef38278cd62ced3ad94616e
  size_bytes: 312
- file: example_grid/database_metadata.yaml
  url: https://raw.githubusercontent.com/BrainsOnBoard/bob_robotics/master/docs_source/example_image_databases/example_grid/database_metadata.yaml
  sha256: 17eb362ee7a7f099709435dae631ab6522d9de2637355ea8b1ce10ef907baf87
  size_bytes: 298
- file: example_grid/image_+000000_+000000_+000010.png
  url: https://raw.githubusercontent.com/BrainsOnBoard/bob_robotics/master/docs_source/example_image_databases/example_grid/image_+000000_+000000_+000010.png
  sha256: 721d589aac990eef0b87e164da43628b396a7c3c34355e737610719d0d799f7a
  size_bytes: 8280
- file: example_grid/image_+000000_+001000_+000010.png
  url: https://raw.githubusercontent.com/BrainsOnBoard/bob_robotics/master/docs_source/example_image_databases/example_grid/image_+000000_+001000_+000010.png
  sha256: 19207184206706b9eaac91d7c73fae1ae4989c4b03b3278a8fde598ccae524f0
  size_bytes: 11462
- file: example_grid/image_+001000_+000000_+000010.png
  url: https://raw.githubusercontent.com/BrainsOnBoard/bob_robotics/master/docs_source/example_image_databases/example_grid/image_+001000_+000000_+000010.png
  sha256: 0d6a99766e684043f096c80d6e840c03fca06069adfd708d80ad1616255a3cf2
  size_bytes: 13518
- file: example_grid/image_+001000_+001000_+000010.png
  url: https://raw.githubusercontent.com/BrainsOnBoard/bob_robotics/master/docs_source/example_image_databases/example_grid/image_+001000_+001000_+000010.png
  sha256: c0a751e0ed269259e89d0f7f826220cded0a11717874f84603d7ca61ebe8d712
  size_bytes: 12573
