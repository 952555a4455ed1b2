"""Kernels: one folder each, with the numpy reference, Taichi and Warp versions and a cost model.

Each kernel's ``__init__`` holds its public function (numpy arrays in and out, any backend),
its benchmark cases, and imports the Taichi or Warp module only when that backend is asked for.
"""
