name: bob-gantry-metadata
kind: bob-metadata
title: 'BoB image database metadata only (no images): a 29x17 gantry grid written by MATLAB (2016-02-05_001)'
collection: bob-metadata-samples
file: gantry-2016-02-05_001
licence: GPL-2.0
attribution: BrainsOnBoard/robot_gantry_matlab (imdb/2016-02-05_001)
homepage: https://github.com/BrainsOnBoard/robot_gantry_matlab
indoor: true
files:
- file: gantry-2016-02-05_001/database_entries.csv
  url: https://raw.githubusercontent.com/BrainsOnBoard/robot_gantry_matlab/c2843e321dfbb7aec15e3b74386467aa3590d7bb/imdb/2016-02-05_001/database_entries.csv
  sha256: 346f7c83d1702965b729f7185e216093ba13e049faead4f704ae6228274d2f3f
  size_bytes: 12328
- file: gantry-2016-02-05_001/database_metadata.yaml
  url: https://raw.githubusercontent.com/BrainsOnBoard/robot_gantry_matlab/c2843e321dfbb7aec15e3b74386467aa3590d7bb/imdb/2016-02-05_001/database_metadata.yaml
  sha256: 16df81affb4344c0dfd0afcf24cc809486ba52da07d0215fb5f76ad177c51f7e
  size_bytes: 536
