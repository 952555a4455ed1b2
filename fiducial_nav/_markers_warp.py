"""Detection in four marker windows (:class:`fiducial_nav.detect.MarkerTracker`) as one compiled
Warp kernel on the CPU, one thread a marker. Given each window's pixels and its threshold mask
(OpenCV's, window by window): the dark (8-connected) and light (4-connected) components by
union-find over the mask's runs, their statistics, the (ring, hole) tests of
:func:`fiducial_nav.detect.find_candidates`, the pair nearest the predicted centre, and its
grey-moment centre (:func:`fiducial_nav.detect.refine_centre`: the dilation by the elliptic
element as intervals row by row, the percentiles from histograms). The numpy path does the same
with OpenCV and gives the same pairs and areas, and centres to rounding (~1e-12 px).
"""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp

wp = import_warp()

OUT = 16  # per marker: found, centre x y, candidate centre x y, ring area, hole area, offset, ring box x y w h, pairs


@wp.func
def _find(parent: wp.array2d(dtype=wp.int32), m: int, i: int):
    r = i
    while parent[m, r] != r:
        parent[m, r] = parent[m, parent[m, r]]
        r = parent[m, r]
    return r


@wp.func
def _unite(parent: wp.array2d(dtype=wp.int32), m: int, a: int, b: int):
    ra = _find(parent, m, a)
    rb = _find(parent, m, b)
    if ra < rb:
        parent[m, rb] = ra
    elif rb < ra:
        parent[m, ra] = rb


@wp.func
def _pct(hist: wp.array3d(dtype=wp.int32), m: int, h: int, n: int, q: float):
    # numpy.percentile(values, q) ("linear") from a 256-bin histogram of n uint8 values
    vd = wp.float64(n - 1) * (wp.float64(q) / wp.float64(100.0))
    lo = int(wp.floor(vd))
    hi = wp.min(lo + 1, n - 1)
    xl = int(-1)
    xh = int(-1)
    cum = int(0)
    for g in range(256):
        cum += hist[m, h, g]
        if xl < 0 and cum > lo:
            xl = g
        if xh < 0 and cum > hi:
            xh = g
            break
    x = wp.float64(xl)
    y = wp.float64(xh)
    t = vd - wp.float64(lo)
    if t >= wp.float64(0.5):
        return y - (y - x) * (wp.float64(1.0) - t)
    return x + (y - x) * t


@wp.kernel
def track_markers(crop: wp.array2d(dtype=wp.uint8), mask: wp.array2d(dtype=wp.uint8),
                  boxes: wp.array2d(dtype=wp.int32), pred: wp.array2d(dtype=wp.float64),
                  par: wp.array(dtype=wp.float64), halfw: wp.array(dtype=wp.int32),
                  rx0: wp.array2d(dtype=wp.int32), rx1: wp.array2d(dtype=wp.int32), ry: wp.array2d(dtype=wp.int32),
                  parent: wp.array2d(dtype=wp.int32), area: wp.array2d(dtype=wp.int32),
                  bx0: wp.array2d(dtype=wp.int32), by0: wp.array2d(dtype=wp.int32),
                  bx1: wp.array2d(dtype=wp.int32), by1: wp.array2d(dtype=wp.int32),
                  sx: wp.array2d(dtype=wp.int64), sy: wp.array2d(dtype=wp.int64),
                  row0: wp.array2d(dtype=wp.int32), diff: wp.array2d(dtype=wp.int32),
                  flags: wp.array2d(dtype=wp.uint8), hist: wp.array3d(dtype=wp.int32), lut: wp.array2d(dtype=wp.float64),
                  out: wp.array2d(dtype=wp.float64)):
    # (array[i] += x would be an atomic add in Warp: plain read-modify-writes here, one thread a marker)
    m = wp.tid()
    X0 = boxes[m, 0]
    Y0 = boxes[m, 1]
    cw = boxes[m, 2] - X0
    ch = boxes[m, 3] - Y0
    min_ring = int(par[0])
    min_hole = int(par[1])
    tol_px = par[2]
    tol_rel = par[3]
    q_lo = par[4]
    q_hi = par[5]
    reach = int(par[6])
    for k in range(OUT):
        out[m, k] = wp.float64(0.0)
    # 1. runs of equal mask value, row by row; each joined to the runs of the row above that touch
    # it (dark: 8-connected, so diagonal contact counts; light: 4-connected)
    nr = int(0)
    prev0 = int(0)
    for y in range(ch):
        row0[m, y] = nr
        x = int(0)
        while x < cw:
            c = mask[m, y * cw + x]
            e = x
            while e + 1 < cw and mask[m, y * cw + e + 1] == c:
                e += 1
            rx0[m, nr] = x
            rx1[m, nr] = e
            ry[m, nr] = y
            parent[m, nr] = nr
            if y > 0:
                grow = int(0)
                if c == wp.uint8(1):
                    grow = 1
                for q in range(prev0, row0[m, y]):
                    if rx0[m, q] > e + grow:
                        break
                    if rx1[m, q] >= x - grow and mask[m, (y - 1) * cw + rx0[m, q]] == c:
                        _unite(parent, m, nr, q)
            nr += 1
            x = e + 1
        prev0 = row0[m, y]
    row0[m, ch] = nr
    # 2. statistics by root run
    for r in range(nr):
        area[m, r] = 0
        sx[m, r] = wp.int64(0)
        sy[m, r] = wp.int64(0)
    for r in range(nr):
        root = _find(parent, m, r)
        parent[m, r] = root
        a = rx0[m, r]
        b = rx1[m, r]
        y = ry[m, r]
        n = b - a + 1
        if area[m, root] == 0:
            bx0[m, root] = a
            bx1[m, root] = b
            by0[m, root] = y
        else:
            bx0[m, root] = wp.min(bx0[m, root], a)
            bx1[m, root] = wp.max(bx1[m, root], b)
        by1[m, root] = y
        area[m, root] = area[m, root] + n
        sx[m, root] = sx[m, root] + wp.int64((a + b) * n // 2)
        sy[m, root] = sy[m, root] + wp.int64(y * n)
    # 3. (ring, hole) pairs: a dark component of ring size strictly inside the window, a light one
    # strictly inside its box, concentric, of plausible area ratio, the ring just left of it;
    # keep the pair nearest the predicted centre
    px = pred[m, 0] - wp.float64(X0)
    py = pred[m, 1] - wp.float64(Y0)
    best = wp.float64(1e300)
    ring = int(-1)
    hole = int(-1)
    pairs = int(0)
    bcx = wp.float64(0.0)
    bcy = wp.float64(0.0)
    boff = wp.float64(0.0)
    for d in range(nr):
        if parent[m, d] != d or mask[m, ry[m, d] * cw + rx0[m, d]] != wp.uint8(1):
            continue
        da = area[m, d]
        if da < min_ring or bx1[m, d] - bx0[m, d] < 2 or by1[m, d] - by0[m, d] < 2:
            continue
        if bx0[m, d] == 0 or by0[m, d] == 0 or bx1[m, d] == cw - 1 or by1[m, d] == ch - 1:
            continue
        darea = wp.float64(da)
        cdx = wp.float64(sx[m, d]) / darea
        cdy = wp.float64(sy[m, d]) / darea
        for j in range(row0[m, by0[m, d]], row0[m, by1[m, d] + 1]):
            if parent[m, j] != j or mask[m, ry[m, j] * cw + rx0[m, j]] != wp.uint8(0):
                continue
            ja = area[m, j]
            if ja < min_hole:
                continue
            if not (bx0[m, j] > bx0[m, d] and by0[m, j] > by0[m, d] and bx1[m, j] < bx1[m, d] and by1[m, j] < by1[m, d]):
                continue
            harea = wp.float64(ja)
            chx = wp.float64(sx[m, j]) / harea
            chy = wp.float64(sy[m, j]) / harea
            off = wp.sqrt((cdx - chx) * (cdx - chx) + (cdy - chy) * (cdy - chy))
            rad = wp.sqrt((darea + harea) / wp.float64(3.141592653589793))
            qa = harea / darea
            if not (off <= tol_px + tol_rel * rad and q_lo < qa and qa < q_hi):
                continue
            # the pixel left of the hole's leftmost column, at that column's middle hole pixel:
            # in that row, the run before the hole's run that holds the column
            hx = bx0[m, j]
            cnt = int(0)
            for y in range(by0[m, j], by1[m, j] + 1):
                for q in range(row0[m, y], row0[m, y + 1]):
                    if parent[m, q] == j and rx0[m, q] == hx:
                        cnt += 1
            want = cnt // 2
            left = int(-1)
            cnt = int(0)
            for y in range(by0[m, j], by1[m, j] + 1):
                for q in range(row0[m, y], row0[m, y + 1]):
                    if parent[m, q] == j and rx0[m, q] == hx:
                        if cnt == want:
                            left = parent[m, q - 1]
                        cnt += 1
            if left != d:
                continue
            pairs += 1
            ccx = (cdx * darea + chx * harea) / (darea + harea)
            ccy = (cdy * darea + chy * harea) / (darea + harea)
            dist = (ccx - px) * (ccx - px) + (ccy - py) * (ccy - py)
            if dist < best:
                best = dist
                ring = d
                hole = j
                bcx = ccx
                bcy = ccy
                boff = off
    out[m, 15] = wp.float64(pairs)
    if ring < 0:
        return
    out[m, 0] = wp.float64(1.0)
    out[m, 3] = bcx + wp.float64(X0)
    out[m, 4] = bcy + wp.float64(Y0)
    out[m, 5] = wp.float64(area[m, ring])
    out[m, 6] = wp.float64(area[m, hole])
    out[m, 7] = boff
    out[m, 8] = wp.float64(bx0[m, ring] + X0)
    out[m, 9] = wp.float64(by0[m, ring] + Y0)
    out[m, 10] = wp.float64(bx1[m, ring] - bx0[m, ring] + 1)
    out[m, 11] = wp.float64(by1[m, ring] - by0[m, ring] + 1)
    out[m, 1] = out[m, 3]
    out[m, 2] = out[m, 4]
    # 4. grey-moment centre over the marker dilated by the elliptic element (refine_centre), in
    # the ring's box grown by reach + 1: per row, the marker's runs of the rows within reach,
    # each widened by the element's half-width at that offset, marked by a difference array;
    # flags: 1 grown, 2 ring, 4 hole
    x0 = wp.max(bx0[m, ring] - reach - 1, 0)
    y0 = wp.max(by0[m, ring] - reach - 1, 0)
    x1 = wp.min(bx1[m, ring] + 1 + reach + 1, cw)
    y1 = wp.min(by1[m, ring] + 1 + reach + 1, ch)
    for g in range(256):
        hist[m, 0, g] = 0
        hist[m, 1, g] = 0
    nband = int(0)
    nring = int(0)
    for y in range(y0, y1):
        for x in range(x0, x1 + 1):
            diff[m, x] = 0
        for dy in range(-reach, reach + 1):
            yy = y + dy
            if yy >= y0 and yy < y1:
                hw = halfw[dy + reach]
                for q in range(row0[m, yy], row0[m, yy + 1]):
                    if parent[m, q] == ring or parent[m, q] == hole:
                        a = wp.max(rx0[m, q] - hw, x0)
                        b = wp.min(rx1[m, q] + hw, x1 - 1)
                        diff[m, a] = diff[m, a] + 1
                        diff[m, b + 1] = diff[m, b + 1] - 1
        for x in range(x0, x1):
            flags[m, y * cw + x] = wp.uint8(0)
        for q in range(row0[m, y], row0[m, y + 1]):
            f = int(0)
            if parent[m, q] == ring:
                f = 2
            elif parent[m, q] == hole:
                f = 4
            if f != 0:
                for x in range(rx0[m, q], rx1[m, q] + 1):
                    flags[m, y * cw + x] = wp.uint8(f)
        run = int(0)
        for x in range(x0, x1):
            run += diff[m, x]
            f = int(flags[m, y * cw + x])
            g = int(crop[m, y * cw + x])
            if f == 2:
                hist[m, 1, g] = hist[m, 1, g] + 1
                nring += 1
            elif f == 0 and run > 0:
                hist[m, 0, g] = hist[m, 0, g] + 1
                nband += 1
            if run > 0:
                flags[m, y * cw + x] = wp.uint8(f | 1)
    if nband < 4 or nring == 0:
        return
    white = _pct(hist, m, 0, nband, 75.0)
    black = _pct(hist, m, 1, nring, 5.0)
    if white - black < wp.float64(8.0):
        return
    inv = wp.float64(1.0) / (white - black)
    for g in range(256):
        lut[m, g] = wp.clamp((white - wp.float64(g)) * inv, wp.float64(0.0), wp.float64(1.0))
    m00 = wp.float64(0.0)
    m10 = wp.float64(0.0)
    m01 = wp.float64(0.0)
    for y in range(y0, y1):
        rs = wp.float64(0.0)
        rx = wp.float64(0.0)
        for x in range(x0, x1):
            if (int(flags[m, y * cw + x]) & 1) != 0:
                dk = lut[m, int(crop[m, y * cw + x])]
                rs += dk
                rx += dk * wp.float64(x - x0)
        m00 += rs
        m10 += rx
        m01 += rs * wp.float64(y - y0)
    out[m, 1] = m10 / m00 + wp.float64(x0 + X0)
    out[m, 2] = m01 / m00 + wp.float64(y0 + Y0)


class MarkerPlan:
    """Scratch buffers for four windows of at most ``capacity`` pixels each, and the recorded
    launch; the windows' pixels and masks are copied in, packed one row per marker."""

    def __init__(self, rt, par: np.ndarray, halfw: np.ndarray, capacity: int):
        dev = rt.device
        self.capacity = capacity
        i32 = wp.int32
        z = lambda shape, dt=i32: wp.zeros(shape, dtype=dt, device=dev)  # noqa: E731
        self.crop, self.mask = z((4, capacity), wp.uint8), z((4, capacity), wp.uint8)
        self.boxes, self.pred = z((4, 4)), z((4, 2), wp.float64)
        self.par = wp.array(par, dtype=wp.float64, device=dev)
        self.halfw = wp.array(halfw, dtype=i32, device=dev)
        runs = [z((4, capacity)) for _ in range(9)] + [z((4, capacity), wp.int64), z((4, capacity), wp.int64)]
        self.row0, self.diff = z((4, capacity + 1)), z((4, capacity + 2))
        self.flags, self.hist, self.lut = z((4, capacity), wp.uint8), z((4, 2, 256)), z((4, 256), wp.float64)
        self.out = z((4, OUT), wp.float64)
        self._keep = runs
        self.cmd = wp.launch(track_markers, dim=4, device=dev, record_cmd=True,
                             inputs=[self.crop, self.mask, self.boxes, self.pred, self.par, self.halfw, *runs,
                                     self.row0, self.diff, self.flags, self.hist, self.lut, self.out])
        self.crop_view, self.mask_view, self.box_view = self.crop.numpy(), self.mask.numpy(), self.boxes.numpy()
        self.pred_view, self.out_view = self.pred.numpy(), self.out.numpy()

    def run(self, windows, masks, boxes: np.ndarray, pred: np.ndarray) -> np.ndarray:
        """Per-marker rows (see ``OUT``) for the four windows' pixels and masks (uint8 2-D arrays),
        their boxes (4, x0 y0 x1 y1) and predicted centres (4, 2), image pixels."""
        for m, (w, k) in enumerate(zip(windows, masks)):
            n = w.size
            self.crop_view[m, :n] = w.ravel()
            self.mask_view[m, :n] = k.ravel()
        self.box_view[...] = boxes
        self.pred_view[...] = pred
        self.cmd.launch()
        return self.out_view.copy()
