"""Experiment (2026-12-18): can the CPU occupancy insertion skip the voxels other rays already
stamped and stay exact? The synthetic room's 307,200 rays at 5 cm (5.6 m range), walked as
studies/ogrid_walk_experiment.py walks them, in two passes: a seed pass (the rays of every S-th
pixel row and column, plain walk), then the other rays with jumps through 4^3-voxel blocks the
seed pass stamped completely. For each ray octant a field gives the size (in blocks) of the
largest full cube ahead of a block; a ray entering a block whose cube is full moves to just
before the cube's far faces by counting each axis's tMax additions (t += tDelta until it
passes the target, so the state is bit for bit the one the step-by-step walk reaches:
exact, OctoMap's arithmetic kept). Prints seed / fullness / field / walk times (median of 5),
the steps (walked + skipped), the steps skipped and the stamped voxels, with the field capped
at 0 (the jump walk's bookkeeping without a jump) and at 64, then the plain walk of all rays
and whether the stamps are equal. Findings in studies/NOTES-ogrid.md.

Run: python studies/ogrid_skip_experiment.py [S]   (Taichi CPU, every hardware thread; S = 4)
"""
import os, sys, time, numpy as np, taichi as ti
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
# its ray set-up and plain walk (ti.init there: float64 literals, every hardware thread)
from ogrid_walk_experiment import branchy as plain, setup  # noqa: E402
from hpec.kernels.raycast._taichi import _pick_axis
from hpec.ogrid.scenes import synthetic_room
S = int(sys.argv[1]) if len(sys.argv) > 1 else 4
pts, o = synthetic_room()
res = 0.05
d = (pts - o).astype(np.float64); L = np.linalg.norm(d, axis=1); u = d / L[:, None]
L = np.minimum(L, 5.6)
N = pts.shape[0]
pix = np.arange(N); pu, pv = pix % 640, pix // 640
seed = (pu % S == 0) & (pv % S == 0)
order = np.concatenate([np.flatnonzero(seed), np.flatnonzero(~seed)])
nseed = int(seed.sum())
u, L = u[order], L[order]
U = ti.ndarray(ti.f64, shape=(N, 3)); U.from_numpy(u)
LL = ti.ndarray(ti.f64, shape=N); LL.from_numpy(L)
n0 = n1 = n2 = 240
BS = 4
nb = n0 // BS
stamp = ti.ndarray(ti.u8, shape=240 ** 3)
dist = ti.ndarray(ti.u8, shape=8 * nb ** 3)
out = ti.ndarray(ti.i64, shape=N)
skipped = ti.ndarray(ti.i64, shape=N)

@ti.kernel
def full_blocks(stamp: ti.types.ndarray(), dist: ti.types.ndarray()):
    for b in range(nb ** 3):
        b0, b1, b2 = b // (nb * nb), (b // nb) % nb, b % nb
        full = 1
        for v in range(BS ** 3):
            j = ((b0 * BS + v // (BS * BS)) * n1 + b1 * BS + (v // BS) % BS) * n2 + b2 * BS + v % BS
            if stamp[j] == 0:
                full = 0
        dist[b] = ti.u8(full)

@ti.kernel
def jumpy(U: ti.types.ndarray(), LL: ti.types.ndarray(), stamp: ti.types.ndarray(), dist: ti.types.ndarray(), out: ti.types.ndarray(),
          skipped: ti.types.ndarray(), a: ti.i32, b: ti.i32):
    for i in range(a, b):
        s0, t0, d0 = setup(U[i, 0], res); s1, t1, d1 = setup(U[i, 1], res); s2, t2, d2 = setup(U[i, 2], res)
        c0, c1, c2 = 120, 120, 120
        j = (c0 * n1 + c1) * n2 + c2
        j0, j1, j2 = s0 * n1 * n2, s1 * n2, s2
        length = LL[i]; n = 0; nj = 0
        tcap = length - ti.f64(0.0867) - ti.f64(1e-7)
        r0 = 0 if s0 > 0 else 3
        r1 = 0 if s1 > 0 else 3
        r2 = 0 if s2 > 0 else 3
        oct = (4 if s0 >= 0 else 0) + (2 if s1 >= 0 else 0) + (1 if s2 >= 0 else 0)
        while True:
            dim = _pick_axis(t0, t1, t2)
            crossed = False
            if dim == 0:
                j += j0; t0 += d0; c0 += s0
                crossed = (c0 & 3) == r0
            elif dim == 1:
                j += j1; t1 += d1; c1 += s1
                crossed = (c1 & 3) == r1
            else:
                j += j2; t2 += d2; c2 += s2
                crossed = (c2 & 3) == r2
            if ti.min(ti.min(t0, t1), t2) > length:
                break
            if stamp[j] == 0:
                stamp[j] = ti.u8(1)
            n += 1
            if crossed:
                bb0, bb1, bb2 = c0 >> 2, c1 >> 2, c2 >> 2
                D = ti.cast(dist[oct * nb * nb * nb + (bb0 * nb + bb1) * nb + bb2], ti.i32)
                if D > 0:
                    T = tcap
                    if s0 != 0:
                        p = (bb0 + D) * 4 - 1 - c0 if s0 > 0 else c0 - (bb0 - D + 1) * 4
                        T = ti.min(T, t0 + p * d0)
                    if s1 != 0:
                        p = (bb1 + D) * 4 - 1 - c1 if s1 > 0 else c1 - (bb1 - D + 1) * 4
                        T = ti.min(T, t1 + p * d1)
                    if s2 != 0:
                        p = (bb2 + D) * 4 - 1 - c2 if s2 > 0 else c2 - (bb2 - D + 1) * 4
                        T = ti.min(T, t2 + p * d2)
                    T -= ti.f64(1e-7)
                    if T > ti.min(ti.min(t0, t1), t2):
                        k0, k1, k2 = 0, 0, 0
                        while True:
                            i0 = t0 < T
                            i1 = t1 < T
                            i2 = t2 < T
                            if not (i0 or i1 or i2):
                                break
                            t0 = ti.select(i0, t0 + d0, t0)
                            t1 = ti.select(i1, t1 + d1, t1)
                            t2 = ti.select(i2, t2 + d2, t2)
                            k0 += ti.cast(i0, ti.i32)
                            k1 += ti.cast(i1, ti.i32)
                            k2 += ti.cast(i2, ti.i32)
                        c0 += s0 * k0; c1 += s1 * k1; c2 += s2 * k2
                        j += k0 * j0 + k1 * j1 + k2 * j2
                        n += k0 + k1 + k2
                        nj += k0 + k1 + k2
        out[i] = n
        skipped[i] = nj

def run(cap, timed=True):
    stamp.fill(0); ti.sync()
    t = [time.perf_counter()]
    plain(U, LL, stamp, out, 0, nseed); ti.sync(); t.append(time.perf_counter())
    full_blocks(stamp, dist); ti.sync(); t.append(time.perf_counter())
    f = dist.to_numpy()[:nb ** 3].reshape(nb, nb, nb).astype(np.int32)
    fields = []
    for oc in range(8):
        s = [1 if oc & 4 else -1, 1 if oc & 2 else -1, 1 if oc & 1 else -1]
        F = f.copy()
        while True:
            P = np.pad(F, 1)
            m = None
            for dd in range(1, 8):
                sh = [s[0] * ((dd >> 2) & 1), s[1] * ((dd >> 1) & 1), s[2] * (dd & 1)]
                v = P[1 + sh[0]:nb + 1 + sh[0], 1 + sh[1]:nb + 1 + sh[1], 1 + sh[2]:nb + 1 + sh[2]]
                m = v if m is None else np.minimum(m, v)
            G = f * (1 + m)
            if np.array_equal(G, F): break
            F = G
        fields.append(np.minimum(F, cap))
    dist.from_numpy(np.concatenate([x.ravel() for x in fields]).astype(np.uint8)); ti.sync(); t.append(time.perf_counter())
    jumpy(U, LL, stamp, dist, out, skipped, nseed, N); ti.sync(); t.append(time.perf_counter())
    return np.diff(t) * 1e3
for cap in (0, 64):
    run(cap)
    ts = np.median([run(cap) for _ in range(5)], axis=0)
    st = stamp.to_numpy()
    print(f"S={S} cap {cap}: seed {ts[0]:.1f} full {ts[1]:.1f} field {ts[2]:.1f} walk {ts[3]:.1f} total {ts.sum():.1f} ms; steps {int(out.to_numpy().sum())} skipped {int(skipped.to_numpy().sum())} stamped {int(st.sum())}")
stamp.fill(0); plain(U, LL, stamp, out, 0, N); ti.sync()
ts = []
for _ in range(5):
    stamp.fill(0); ti.sync(); a = time.perf_counter(); plain(U, LL, stamp, out, 0, N); ti.sync(); ts.append((time.perf_counter() - a) * 1e3)
print("plain", np.median(ts), int(out.to_numpy().sum()), int(stamp.to_numpy().sum()), "equal:", np.array_equal(st, stamp.to_numpy()))
