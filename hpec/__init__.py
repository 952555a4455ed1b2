"""hpec: navigation kernels on numpy, Taichi and Warp, measured against their peers.

Importing hpec imports neither taichi nor warp; :mod:`hpec.backends` does, when a backend
is asked for.
"""

__version__ = "0.1.0"
