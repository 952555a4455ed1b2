"""numpy reference of the SGM stages. Every stage is integer arithmetic, so the Taichi and Warp
versions must agree bit for bit.

Conventions shared by all backends:
- census: bit k (row-major over the window, centre skipped, first offset in the highest bit)
  is ``I(neighbour) < I(centre)``; coordinates outside the image are clamped to the border.
- cost C[y, x, k] = popcount(census_L[y, x] ^ census_R[y, x - d]) with d = min_d + k; where
  x - d falls outside the right image the cost is the census bit count (the worst).
- aggregation: L_r(p, k) = C(p, k) + min(L_r(q, k), L_r(q, k +- 1) + P1, min L_r(q) + P2') -
  min L_r(q), q = p - r; a path starts (L = C) where q is outside the image. S = sum over paths.
- selection: k* = first argmin of S; uniqueness, parabolic subpixel in 1/16 px with floor
  division as OpenCV; right winner by the diagonal S[y, xr + d, k]; left-right check.
"""

from __future__ import annotations

import numpy as np

from hpec.kernels.sgm.params import DISP_SCALE, PATHS, SGMParams

BIG = 1 << 28
NONE = 2**31 - 1  # "no cell": above any int32 cost, also BM's window sums (which can pass BIG)


def census(img: np.ndarray, width: int, height: int) -> np.ndarray:
    """Census codes (H, W) uint64 of an integer image (H, W)."""
    h, w = img.shape
    rx, ry = width // 2, height // 2
    pad = np.pad(img.astype(np.int32), ((ry, ry), (rx, rx)), mode="edge")
    centre = pad[ry : ry + h, rx : rx + w]
    code = np.zeros((h, w), np.uint64)
    for dy in range(-ry, ry + 1):
        for dx in range(-rx, rx + 1):
            if dy == 0 and dx == 0:
                continue
            nb = pad[ry + dy : ry + dy + h, rx + dx : rx + dx + w]
            code = (code << np.uint64(1)) | (nb < centre).astype(np.uint64)
    return code


def cost_volume(cl: np.ndarray, cr: np.ndarray, min_d: int, num_d: int, bits: int) -> np.ndarray:
    """Hamming costs (H, W, D) uint8."""
    h, w = cl.shape
    c = np.full((h, w, num_d), bits, np.uint8)
    for k in range(num_d):
        d = min_d + k
        lo, hi = max(0, d), min(w, w + d)  # x with 0 <= x - d < w
        if lo < hi:
            c[:, lo:hi, k] = np.bitwise_count(cl[:, lo:hi] ^ cr[:, lo - d : hi - d])
    return c


def intensity_cost(left: np.ndarray, right: np.ndarray, min_d: int, num_d: int, kind: str) -> np.ndarray:
    """AD or BT costs (H, W, D) uint8, capped at 255; 255 where x - d leaves the right image.

    BT (Birchfield & Tomasi 1998) in doubled units so half-pixel means stay integers:
    d_LR = max(0, 2 I_L - 2 max(R), 2 min(R) - 2 I_L) over R in {R(x'), (R(x')+R(x'-1))/2,
    (R(x')+R(x'+1))/2}, the same the other way round; cost = (min(d_LR, d_RL) + 1) // 2.
    """
    h, w = left.shape
    L, R = left.astype(np.int32), right.astype(np.int32)
    c = np.full((h, w, num_d), 255, np.uint8)

    def half_range(img):  # doubled min and max of the pixel and its half-way neighbours
        pad = np.pad(img, ((0, 0), (1, 1)), mode="edge")
        two = 2 * img
        lo_mid, hi_mid = img + pad[:, :-2], img + pad[:, 2:]
        return np.minimum(np.minimum(two, lo_mid), hi_mid), np.maximum(np.maximum(two, lo_mid), hi_mid)

    lmin, lmax = half_range(L)
    rmin, rmax = half_range(R)
    for k in range(num_d):
        d = min_d + k
        lo, hi = max(0, d), min(w, w + d)
        if lo >= hi:
            continue
        il, ir = L[:, lo:hi], R[:, lo - d : hi - d]
        if kind == "ad":
            v = np.abs(il - ir)
        else:
            d_lr = np.maximum(0, np.maximum(2 * il - rmax[:, lo - d : hi - d], rmin[:, lo - d : hi - d] - 2 * il))
            d_rl = np.maximum(0, np.maximum(2 * ir - lmax[:, lo:hi], lmin[:, lo:hi] - 2 * ir))
            v = (np.minimum(d_lr, d_rl) + 1) // 2
        c[:, lo:hi, k] = np.minimum(v, 255)
    return c


def _step(cs, lp, p1, p2e):
    minp = lp.min(axis=-1, keepdims=True)
    up = np.full_like(lp, BIG)
    up[..., 1:] = lp[..., :-1] + p1
    dn = np.full_like(lp, BIG)
    dn[..., :-1] = lp[..., 1:] + p1
    cand = np.minimum(np.minimum(lp, up), np.minimum(dn, minp + p2e))
    return cs + cand - minp


def _p2(params: SGMParams, ip, iq):
    if not params.adaptive_p2:
        return params.p2
    step = np.abs(ip.astype(np.int32) - iq.astype(np.int32))
    return np.maximum(params.p1, params.p2 // np.maximum(step, 1))[..., None]


def aggregate(c: np.ndarray, img: np.ndarray, params: SGMParams) -> np.ndarray:
    """Summed path costs S (H, W, D) int32."""
    h, w, _ = c.shape
    ci = c.astype(np.int32)
    s = np.zeros(c.shape, np.int32)
    for dy, dx in PATHS[params.paths]:
        if dy == 0:
            xs = range(w) if dx > 0 else range(w - 1, -1, -1)
            lp = None
            for x in xs:
                cur = ci[:, x, :] if lp is None else _step(ci[:, x, :], lp, params.p1, _p2(params, img[:, x], img[:, x - dx]))
                s[:, x, :] += cur
                lp = cur
            continue
        ys = range(h) if dy > 0 else range(h - 1, -1, -1)
        lp = None
        for y in ys:
            if lp is None:
                cur = ci[y].copy()
            else:
                # predecessor of (y, x) is (y - dy, x - dx): shift the previous row by dx
                pred = np.full_like(lp, 0)
                ok = np.ones(w, bool)
                if dx == 1:
                    pred[1:], ok[0] = lp[:-1], False
                elif dx == -1:
                    pred[:-1], ok[-1] = lp[1:], False
                else:
                    pred = lp
                iq = np.zeros(w, img.dtype)
                if dx == 1:
                    iq[1:] = img[y - dy, :-1]
                elif dx == -1:
                    iq[:-1] = img[y - dy, 1:]
                else:
                    iq = img[y - dy]
                p2e = _p2(params, img[y], iq)
                if isinstance(p2e, np.ndarray):
                    p2e = p2e  # (w, 1)
                cur = _step(ci[y], pred, params.p1, p2e)
                cur[~ok] = ci[y][~ok]
            s[y] += cur
            lp = cur
    return s


def subpixel_offset16(sp, sn, best):
    """Parabola through the costs at k*-1, k*, k*+1, in 1/16 px, rounded as OpenCV does:
    floor(((sp - sn) * 16 + denom2) / (2 denom2)), denom2 = max(sp + sn - 2 best, 1). The
    numerator is shifted by 16 denom2 (and 8 taken off after) so that it is never negative
    and floor and C's truncating division agree on every backend."""
    denom2 = np.maximum(sp + sn - 2 * best, 1)
    return ((sp - sn) * DISP_SCALE + 17 * denom2) // (2 * denom2) - 8


def select(s: np.ndarray, min_d: int, params: SGMParams) -> tuple[np.ndarray, np.ndarray]:
    """Left winner: (disp16 int16 before the LR check and median, k* int32). Invalid: (min_d-1)*16."""
    h, w, nd = s.shape
    invalid = (min_d - 1) * DISP_SCALE
    k = s.argmin(axis=2).astype(np.int32)
    best = np.take_along_axis(s, k[..., None], 2)[..., 0].astype(np.int64)
    masked = s.copy()
    for off in (-1, 0, 1):
        j = np.clip(k + off, 0, nd - 1)
        np.put_along_axis(masked, j[..., None], BIG, axis=2)
    second = masked.min(axis=2).astype(np.int64)
    ok = best * 10000 <= second * params.uniqueness_x10000
    disp16 = (min_d + k).astype(np.int32) * DISP_SCALE
    if params.subpixel:
        inner = (k > 0) & (k < nd - 1)
        km = np.clip(k - 1, 0, nd - 1)[..., None]
        kp = np.clip(k + 1, 0, nd - 1)[..., None]
        sp = np.take_along_axis(s, km, 2)[..., 0].astype(np.int64)
        sn = np.take_along_axis(s, kp, 2)[..., 0].astype(np.int64)
        disp16 = disp16 + np.where(inner, subpixel_offset16(sp, sn, best), 0).astype(np.int32)
    disp16 = np.where(ok, disp16, invalid).astype(np.int16)
    return disp16, k


def right_winner(s: np.ndarray, min_d: int) -> np.ndarray:
    """Right-view winner (absolute disparity, int32) by the diagonal search: S[y, xr + d, k]."""
    h, w, nd = s.shape
    sr = np.full(s.shape, NONE, np.int32)
    for k in range(nd):
        d = min_d + k
        lo, hi = max(0, -d), min(w, w - d)  # xr with 0 <= xr + d < w
        if lo < hi:
            sr[:, lo:hi, k] = s[:, lo + d : hi + d, k]
    return (sr.argmin(axis=2) + min_d).astype(np.int32)


def lr_check(disp16: np.ndarray, k: np.ndarray, dright: np.ndarray, min_d: int, max_diff: int) -> np.ndarray:
    """Invalidate left pixels whose right match disagrees by more than ``max_diff`` px."""
    h, w = disp16.shape
    invalid = (min_d - 1) * DISP_SCALE
    dl = min_d + k
    xr = np.arange(w)[None, :] - dl
    inside = (xr >= 0) & (xr < w)
    dr = np.take_along_axis(dright, np.clip(xr, 0, w - 1), axis=1)
    ok = inside & (np.abs(dl - dr) <= max_diff)
    return np.where(ok, disp16, invalid).astype(np.int16)


def median3(disp16: np.ndarray) -> np.ndarray:
    """3x3 median with the border replicated."""
    h, w = disp16.shape
    pad = np.pad(disp16, 1, mode="edge")
    stack = np.stack([pad[y : y + h, x : x + w] for y in range(3) for x in range(3)])
    return np.sort(stack, axis=0)[4]


class SGMPlan:
    """The whole pipeline on host arrays; stages kept for agreement tests."""

    aggregation = "line"  # each path added into the summed costs in turn (the study's line cost model)

    def __init__(self, rt, shape, min_d: int, num_d: int, params: SGMParams):
        self.shape, self.min_d, self.num_d, self.params = shape, min_d, num_d, params
        self.stages: dict[str, np.ndarray] = {}

    def upload(self, left: np.ndarray, right: np.ndarray) -> None:
        self.left, self.right = left, right

    def run(self) -> None:
        p, st = self.params, self.stages
        if p.cost == "census":
            st["census_left"] = census(self.left, p.census_width, p.census_height)
            st["census_right"] = census(self.right, p.census_width, p.census_height)
            st["cost"] = cost_volume(st["census_left"], st["census_right"], self.min_d, self.num_d, p.census_bits)
        else:
            st["cost"] = intensity_cost(self.left, self.right, self.min_d, self.num_d, p.cost)
        st["summed"] = aggregate(st["cost"], self.left, p)
        disp16, k = select(st["summed"], self.min_d, p)
        st["selected"] = disp16
        if p.lr_check:
            st["right"] = right_winner(st["summed"], self.min_d)
            disp16 = lr_check(disp16, k, st["right"], self.min_d, p.lr_max_diff)
        st["checked"] = disp16
        st["disparity16"] = median3(disp16) if p.median else disp16

    def device_disparity(self):
        """The last run's int16 disparity where it was computed (not a copy)."""
        return self.stages["disparity16"]

    def fetch(self) -> np.ndarray:
        return self.stages["disparity16"].copy()

    def fetch_stage(self, name: str) -> np.ndarray:
        return self.stages[name].copy()
