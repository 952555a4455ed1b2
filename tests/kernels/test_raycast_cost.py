import numpy as np

from hpec.kernels import raycast


def test_steps_model_counts_the_walk(rng):
    pts = rng.uniform([-2, -1.5, 0.5], [2, 1.5, 4], (2000, 3))
    org = rng.uniform(-0.2, 0.2, 3)
    walked = raycast.ray_keys(org, pts, 0.05).size  # one key per step (the origin's voxel in place of the end's)
    assert abs(raycast.ray_steps(pts, org, 0.05) - walked) <= 1e-3 * walked


def test_insertion_cost_counts():
    c = raycast.insertion_cost(n_rays=10, steps=1000, box_cells=5000, touched=200, swept=512)
    assert c.bytes_min == 20 * 10 + 20 + 10 * 200  # 5000 voxels: 20 block flags
    assert c.flops == 10 * (25 + 15 + 12 + 2) + 1000 + 200
    assert c.int_ops == 10 * 20 + 1000 * 3 + 20 + 512
    assert raycast.insertion_cost(10, 1000, 5000, 200).int_ops == c.int_ops - 512 + 200  # swept defaults to touched
    # the block map: its window's blocks looked at, the touched ones' index entries and pairs
    b = raycast.insertion_cost(10, 1000, 5000, 200, swept=3 * 512, window_blocks=40, touched_blocks=3)
    assert b.int_ops == c.int_ops - 512 + 3 * 512 + 128 * 40
    assert b.bytes_min == c.bytes_min + 40 + 24 * 3
