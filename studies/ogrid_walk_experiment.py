"""Experiment (2026-12-15): is the CPU occupancy insertion's ray walk limited by branches, and
would a branchless or a 4-rays-a-thread interleaved walk run faster in Taichi 1.7? The synthetic
room's 307,200 rays at 5 cm (5.6 m range), walked from the box centre with the raycast kernel's
stepping rule (smallest tMax, ties z over y over x) and a read-before-write stamp, without the
rest of the insertion. Prints each walker's median of 5 runs, the steps and the stamped voxels
(the same for both, or the comparison means nothing). Findings in studies/NOTES-ogrid.md.

Run: python studies/ogrid_walk_experiment.py   (Taichi CPU, every hardware thread)
"""
import time, numpy as np, taichi as ti
ti.init(arch=ti.cpu, log_level=ti.WARN, default_fp=ti.f64)  # f64 literals: the walk in float64, as the kernel
from hpec.kernels.raycast._taichi import _pick_axis  # noqa: E402
from hpec.ogrid.scenes import synthetic_room
pts, o = synthetic_room()
res = 0.05
d = (pts - o).astype(np.float64); L = np.linalg.norm(d, axis=1); u = d / L[:, None]
L = np.minimum(L, 5.6)
N = pts.shape[0]
U = ti.ndarray(ti.f64, shape=(N, 3)); U.from_numpy(u)
LL = ti.ndarray(ti.f64, shape=N); LL.from_numpy(L)
n1, n2 = 240, 240
stamp = ti.ndarray(ti.u8, shape=240 ** 3)
out = ti.ndarray(ti.i64, shape=N)

@ti.func
def setup(ux, res):
    t = ti.f64(1e300)
    dd = 0.0
    s = 0
    if ux > 0:
        s, t, dd = 1, 0.5 * res / ux, res / ux
    elif ux < 0:
        s, t, dd = -1, -0.5 * res / ux, -res / ux
    return s, t, dd

@ti.kernel
def branchy(U: ti.types.ndarray(), LL: ti.types.ndarray(), stamp: ti.types.ndarray(), out: ti.types.ndarray(),
            a: ti.i32, b: ti.i32):
    # rays a .. b - 1
    for i in range(a, b):
        s0, t0, d0 = setup(U[i, 0], res)
        s1, t1, d1 = setup(U[i, 1], res)
        s2, t2, d2 = setup(U[i, 2], res)
        j = (120 * n1 + 120) * n2 + 120
        j0, j1, j2 = s0 * n1 * n2, s1 * n2, s2
        length = LL[i]
        n = 0
        while True:
            dim = _pick_axis(t0, t1, t2)  # the kernel's own rule
            if dim == 0:
                j += j0; t0 += d0
            elif dim == 1:
                j += j1; t1 += d1
            else:
                j += j2; t2 += d2
            if ti.min(ti.min(t0, t1), t2) > length:
                break
            if stamp[j] == 0:
                stamp[j] = ti.u8(1)
            n += 1
        out[i] = n

@ti.kernel
def quad(U: ti.types.ndarray(), LL: ti.types.ndarray(), stamp: ti.types.ndarray(), out: ti.types.ndarray()):
    for g in range(U.shape[0] // 4):
        J = ti.Vector([0, 0, 0, 0], dt=ti.i64)
        A0 = ti.Vector([0, 0, 0, 0], dt=ti.i64); A1 = ti.Vector([0, 0, 0, 0], dt=ti.i64); A2 = ti.Vector([0, 0, 0, 0], dt=ti.i64)
        T0 = ti.Vector([0.0] * 4, dt=ti.f64); T1 = ti.Vector([0.0] * 4, dt=ti.f64); T2 = ti.Vector([0.0] * 4, dt=ti.f64)
        D0 = ti.Vector([0.0] * 4, dt=ti.f64); D1 = ti.Vector([0.0] * 4, dt=ti.f64); D2 = ti.Vector([0.0] * 4, dt=ti.f64)
        Lg = ti.Vector([0.0] * 4, dt=ti.f64)
        Nn = ti.Vector([0, 0, 0, 0], dt=ti.i64)
        for r in ti.static(range(4)):
            i = g * 4 + r
            s0, t0, d0 = setup(U[i, 0], res)
            s1, t1, d1 = setup(U[i, 1], res)
            s2, t2, d2 = setup(U[i, 2], res)
            J[r] = (120 * n1 + 120) * n2 + 120
            A0[r], A1[r], A2[r] = s0 * n1 * n2, s1 * n2, s2
            T0[r], T1[r], T2[r], D0[r], D1[r], D2[r] = t0, t1, t2, d0, d1, d2
            Lg[r] = LL[i]
        live = 4
        while live > 0:
            live = 0
            for r in ti.static(range(4)):
                if ti.min(ti.min(T0[r], T1[r]), T2[r]) <= Lg[r]:
                    b0 = (T0[r] < T1[r]) & (T0[r] < T2[r])
                    b1 = (T0[r] >= T1[r]) & (T1[r] < T2[r])
                    J[r] += ti.select(b0, A0[r], ti.select(b1, A1[r], A2[r]))
                    T0[r] += ti.select(b0, D0[r], 0.0)
                    T1[r] += ti.select(b1, D1[r], 0.0)
                    T2[r] += ti.select(b0 | b1, 0.0, D2[r])
                    if ti.min(ti.min(T0[r], T1[r]), T2[r]) <= Lg[r]:
                        j = J[r]
                        if stamp[j] == 0:
                            stamp[j] = ti.u8(1)
                        Nn[r] += 1
                        live += 1
        for r in ti.static(range(4)):
            out[g * 4 + r] = Nn[r]

if __name__ == "__main__":
    walkers = {"branchy": lambda: branchy(U, LL, stamp, out, 0, N), "quad": lambda: quad(U, LL, stamp, out)}
    for name in ("branchy", "quad", "branchy", "quad"):
        stamp.fill(0)
        walkers[name](); ti.sync()
        ts = []
        for _ in range(5):
            stamp.fill(0); ti.sync()
            a = time.perf_counter(); walkers[name](); ti.sync(); ts.append((time.perf_counter() - a) * 1e3)
        o_ = out.to_numpy()
        print(name, "ms", round(float(np.median(ts)), 1), "steps", int(o_.sum()), "stamped", int(stamp.to_numpy().sum()))
