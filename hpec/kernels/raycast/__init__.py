"""Ray casting of scans into voxel keys with OctoMap's exact arithmetic (numpy reference).

The Taichi and Warp versions (one thread per ray, then de-duplication) are the next step of
issue 4; until they exist the numpy reference is the only implementation.
"""

from hpec.kernels.raycast._numpy import TREE_MAX, coord_to_key, discretize, key_to_coord, pack, ray_keys, scan_update, unpack
from hpec.kernels.raycast.cost import insertion_cost, ray_steps

__all__ = ["TREE_MAX", "coord_to_key", "discretize", "key_to_coord", "pack", "unpack", "ray_keys", "scan_update",
           "insertion_cost", "ray_steps"]
