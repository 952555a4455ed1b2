"""numpy reference of the localiser's normal equations."""

from __future__ import annotations

import numpy as np

from hpec.kernels.register import BATCH, NTERMS, check_search, levenberg_marquardt


def upload_field(rt, packed):
    return packed


class RegisterPlan:
    def __init__(self, rt, p, packed, shape, origin, res, delta, cutoff):
        self.p, self.packed, self.shape, self.origin, self.res = p, packed, np.array(shape), origin, res
        self.delta, self.cutoff = delta, cutoff

    def sample(self, x):
        u = (x - self.origin) / self.res
        s = self.shape
        inside = np.all((u >= 0) & (u <= s - 1.000001), axis=1)
        u = np.clip(u, 0, s - 1.000001)
        i = np.floor(u).astype(np.int64)
        f = u - i
        sy, sz = s[1] * s[2], s[2]
        base = i[:, 0] * sy + i[:, 1] * sz + i[:, 2]
        acc = np.zeros((x.shape[0], 4))
        for dx in (0, 1):
            wx = f[:, 0] if dx else 1 - f[:, 0]
            for dy in (0, 1):
                wxy = wx * (f[:, 1] if dy else 1 - f[:, 1])
                for dz in (0, 1):
                    acc += (wxy * (f[:, 2] if dz else 1 - f[:, 2]))[:, None] * self.packed[base + (dx * sy + dy * sz + dz)]
        return acc[:, 0], acc[:, 1:], inside

    def normal_equations(self, T):
        x = self.p @ T[:3, :3].T + T[:3, 3]
        d, g, inside = self.sample(x)
        delta, cutoff = self.delta, self.cutoff
        w = np.where(inside & (d <= cutoff), np.where(d <= delta, 1.0, delta / np.maximum(d, 1e-12)), 0.0)
        rho = np.where(d <= delta, 0.5 * d * d, delta * (d - 0.5 * delta))
        cost = float(np.sum(np.where(w > 0, rho, 0.5 * delta * cutoff)))
        J = np.concatenate([np.cross(x, g), g], axis=1)
        H = (J * w[:, None]).T @ J
        b = (J * w[:, None]).T @ d
        good = inside & (d <= delta)
        out = np.zeros(NTERMS)
        out[:21], out[21:27], out[27], out[28], out[29] = H[np.triu_indices(6)], b, cost, good.sum(), np.sum(d[good] ** 2)
        return out

    def solve(self, T0, tol, max_iterations, on_device=None, batch=BATCH):
        """The search on the host (numpy has no device to run it on: ``on_device=True`` is an error)."""
        if on_device:
            raise ValueError("the numpy backend runs the search on the host; on_device=True needs Taichi or Warp")
        check_search(tol, max_iterations, batch)
        return levenberg_marquardt(self.normal_equations, T0, tol, max_iterations)
