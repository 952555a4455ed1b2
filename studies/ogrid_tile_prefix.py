"""How many DDA steps could tiles of pixels share? The synthetic room (640x480, 5 cm), each ray's
Amanatides-Woo walk in float64 (numpy, vectorised over the rays; the same 40.7 M steps as the
kernels count), then for tiles of T x T pixels the steps every ray of the tile takes alike (the
same step signs and the same axis at each step): one level of tiles, and a quad-tree where each
node walks only the steps its parent did not share. An upper bound on what a bundled walk could
save (it ignores the rounding margins an exact one needs). Measured 2026-12-22: 1.19x fewer steps
at best, so the idea in NOTES-ogrid.md was dropped.

    python3 studies/ogrid_tile_prefix.py
"""
import numpy as np, time
from hpec.ogrid.scenes import synthetic_room
pts, o = synthetic_room()
res = 0.05
H, W = 480, 640
d = pts - o
length = np.linalg.norm(d, axis=1)
u = d / length[:, None]
key = lambda x: np.floor(x / res).astype(np.int64)
ko = key(o)
ke = key(pts)
step = np.sign(u).astype(np.int64)
with np.errstate(divide="ignore", invalid="ignore"):
    border = (ko + (step > 0)) * res  # the next face along each axis
    tmax = np.where(step != 0, (border - o) / u, np.inf)
    tdelta = np.where(step != 0, res / np.abs(u), np.inf)
n = len(u)
cur = np.repeat(ko[None], n, 0)
alive = ~np.all(cur == ke, axis=1)
L = np.zeros(n, np.int32)
axes = []
t0 = time.time()
while alive.any():
    a = np.argmin(tmax, axis=1)
    a = np.where(alive, a, 3)  # 3: ended
    axes.append(a.astype(np.int8))
    idx = np.nonzero(alive)[0]
    aa = a[idx]
    cur[idx, aa] += step[idx, aa]
    tmax[idx, aa] += tdelta[idx, aa]
    L[idx] += 1
    done = np.all(cur[idx] == ke[idx], axis=1) | (tmax[idx].min(axis=1) > length[idx])
    alive[idx[done]] = False
A = np.stack(axes, 1)  # (n, steps) int8, 3 after the end
print("steps total %.1f M, max %d, %.1f s" % (L.sum() / 1e6, A.shape[1], time.time() - t0))
A = A.reshape(H, W, -1)
sg = step.reshape(H, W, 3)
Lr = L.reshape(H, W)

def prefix(T):
    """per T x T tile: steps shared by all its rays (same signs, same axis choices, none ended)."""
    h, w = H // T, W // T
    At = A[: h * T, : w * T].reshape(h, T, w, T, -1).transpose(0, 2, 1, 3, 4).reshape(h, w, T * T, -1)
    St = sg[: h * T, : w * T].reshape(h, T, w, T, 3).transpose(0, 2, 1, 3, 4).reshape(h, w, T * T, 3)
    same_sign = np.all(St == St[:, :, :1], axis=(2, 3))
    eq = np.all(At == At[:, :, :1], axis=2) & (At[:, :, 0] != 3)
    P = np.argmin(np.concatenate([eq, np.zeros(eq.shape[:2] + (1,), bool)], 2), axis=2)  # first step not shared
    return np.where(same_sign, P, 0)

total = L.sum()
prefixes = {T: prefix(T) for T in (32, 16, 8, 4, 2)}  # once each: the quad-trees below share them
prefixes[1] = Lr
for top in (4, 8, 16, 32):
    sizes = [s for s in (32, 16, 8, 4, 2, 1) if s <= top]
    executed = 0
    parent = None
    for T in sizes:
        P = prefixes[T]
        if parent is not None:
            rep = np.kron(parent, np.ones((2, 2), int))[: P.shape[0], : P.shape[1]]
            P = np.maximum(P, rep)  # a child shares at least its parent's prefix
            executed += (P - rep).sum()
        else:
            executed += P.sum()
        parent = P
    print(f"quad-tree from {top}x{top} tiles: {executed / 1e6:.1f} M steps walked of {total / 1e6:.1f} M ({total / executed:.2f}x fewer)")
for T in (2, 4, 8, 16):
    P = prefixes[T]
    print(f"{T}x{T} tiles alone: mean shared prefix {P.mean():.1f} steps of mean ray {Lr.mean():.1f}")
