"""SLAM on the occupancy grid (the thesis' section 4.5): a distance field of the map
(:mod:`hpec.kernels.edt`), scan-to-map localisation (:mod:`hpec.slam.localise`)."""
