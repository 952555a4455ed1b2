"""Detection of the four-CCC target in a grey image.

Steps (the thesis' section 3.3): threshold (Otsu's global level, or an adaptive local mean);
connected components of the dark pixels (8-connected) and of the light ones (4-connected, the
dual, so a dark ring's hole is one light component); for each light component off the image
border, the dark component just left of it; a marker candidate when that dark component's box
holds the light one, their centroids agree (within 0.5 px + 10 % of the marker's radius) and
the area ratio light / dark is plausible. A found marker's centre is then refined from grey-level
moments (:func:`refine_centre`): the darkness-weighted centroid of the ring, which is the
image of the annulus' area centroid whatever the blur and free of the threshold's bias. A target is four candidates of
similar size of which one, the key (see :mod:`fiducial_nav.target`), has an area ratio clearly
below (or above) the other three's, which agree; they must form a convex quadrilateral with
sides of several marker radii, and are ordered clockwise from the key.

Statuses: ``ok``; ``no_target`` (no candidate); ``partial`` (fewer than four candidates); ``ambiguous`` (two or more consistent sets);
``inconsistent`` (four or more candidates but no set passes the geometric tests). A blank,
black or saturated frame gives ``no_target``.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from fiducial_nav.target import Target, _signed_area, _succ


@dataclass(frozen=True)
class DetectParams:
    """``threshold``: "otsu", "adaptive" or a fixed grey level (0..255, dark means <= it);
    ``block``/``offset``: the adaptive threshold's window (odd, pixels) and offset below the
    local mean; ``min_ring_area``: pixels of a candidate's dark ring; ``max_candidates``: more
    are an ``ambiguous`` frame rather than a combinatorial search; ``size_ratio_max``: largest
    ratio of two markers' radii in one target; ``key_factor``: how much lower (or higher) the
    key's area ratio must be than the others', which must agree within that factor;
    ``area_ratio_range``: plausible hole / ring areas (the default target's are 0.19 and 0.73,
    so a quarter of the lower to four times the higher)."""

    threshold: str | int = "adaptive"
    block: int = 51
    offset: float = 7.0
    min_ring_area: int = 8
    min_hole_area: int = 3
    max_candidates: int = 12
    centre_tolerance_px: float = 0.5
    centre_tolerance_rel: float = 0.10
    size_ratio_max: float = 3.0
    key_factor: float = 1.6
    area_ratio_range: tuple[float, float] = (0.04, 3.0)

    def __post_init__(self):
        t = self.threshold
        if isinstance(t, str):
            if t not in ("otsu", "adaptive"):
                raise ValueError(f"threshold must be 'otsu', 'adaptive' or a grey level, got {t!r}")
        elif isinstance(t, bool) or not isinstance(t, (int, np.integer)) or not 0 <= t <= 255:
            raise ValueError(f"threshold must be 'otsu', 'adaptive' or a grey level 0..255, got {t!r}")
        if self.block < 3 or self.block % 2 == 0:
            raise ValueError(f"block must be an odd window of at least 3 pixels, got {self.block}")


@dataclass
class Candidate:
    centre: np.ndarray  # (2,) pixels: the ring's darkness-weighted centroid (see refine_centre)
    ring_area: int
    hole_area: int
    offset: float  # pixels between the ring's and the hole's centroids
    box: tuple[int, int, int, int] = (0, 0, 0, 0)  # the ring's x, y, width, height
    labels: tuple[int, int] = (0, 0)  # the ring's dark and the hole's light component labels

    @property
    def area_ratio(self) -> float:
        return self.hole_area / self.ring_area

    @property
    def radius(self) -> float:
        return math.sqrt((self.ring_area + self.hole_area) / math.pi)


@dataclass
class Detection:
    status: str
    centres: np.ndarray | None = None  # (4, 2) pixels in marker-id order, when ok
    candidates: list[Candidate] = field(default_factory=list)
    message: str = ""
    radii: np.ndarray | None = None  # (4,) pixels, equivalent radius of each marker's filled disc

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def grey(image) -> np.ndarray:
    """A uint8 grey image from uint8 grey (H, W) or colour (H, W, 3), checked."""
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise TypeError(f"image must be uint8, got {a.dtype}")
    if a.ndim == 3 and a.shape[2] == 3:
        import cv2

        a = cv2.cvtColor(a, cv2.COLOR_BGR2GRAY)
    if a.ndim != 2:
        raise ValueError(f"image must be (H, W) grey or (H, W, 3) colour, got shape {a.shape}")
    if min(a.shape) < 8:
        raise ValueError(f"image too small: {a.shape}")
    return np.ascontiguousarray(a)


def dark_mask(img: np.ndarray, params: DetectParams, backend: str = "numpy", device: str = "cpu") -> np.ndarray:
    """uint8 mask (1 = dark) of the threshold step, by :mod:`hpec.kernels.threshold` on
    ``backend`` (numpy: OpenCV's adaptiveThreshold; Taichi and Warp bit-exact with it). Otsu's
    level is found on the host (OpenCV) and applied as a fixed level."""
    import cv2

    from hpec.kernels import threshold

    t = params.threshold
    if t == "adaptive":
        return threshold.dark_mask(img, block=params.block, offset=params.offset, backend=backend, device=device)
    if t == "otsu":
        if int(img.max()) - int(img.min()) < 16:  # no contrast: nothing to split
            return np.zeros_like(img)
        level, _ = cv2.threshold(img, 0, 1, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    else:
        level = t
    return threshold.dark_mask(img, method="fixed", level=int(level), backend=backend, device=device)


_X, _Y, _W, _H, _A = 0, 1, 2, 3, 4  # cv2.CC_STAT_LEFT, TOP, WIDTH, HEIGHT, AREA
WHOLE_LIGHT_PIXELS = 65536  # up to this many pixels the numpy path labels the light regions once (measured crossover ~60-100k)


def _enclosed(params, boxes, areas, c_dark, sl, cl, shift):
    """The (ring, hole) pairs that pass the box, concentricity and area-ratio tests, all rings at
    once: ``boxes`` (R, 4) the rings' x, y, w, h and ``areas``/``c_dark`` their areas and
    centroids; ``sl``/``cl`` the light components' stats and centroids, whose coordinates plus
    ``shift`` are the rings'. Returns (ring index, light label, candidate centre, centroid
    offset) arrays in ring-major, label order (a ring's enclosed holes by label)."""
    light = np.flatnonzero(sl[:, _A] >= params.min_hole_area)
    light = light[light > 0]
    lx, ly = sl[light, _X], sl[light, _Y]
    bx, by = boxes[:, 0:1] - shift[0], boxes[:, 1:2] - shift[1]  # ring boxes in the light labels' coordinates
    # enclosed: strictly inside the ring's box
    inside = (lx > bx) & (ly > by) & (lx + sl[light, _W] < bx + boxes[:, 2:3]) & (ly + sl[light, _H] < by + boxes[:, 3:4])
    i, jj = np.nonzero(inside)
    j = light[jj]
    darea, area = areas[i].astype(np.float64), sl[j, _A].astype(np.float64)
    c_hole = cl[j] + shift
    d = c_dark[i] - c_hole
    off = np.hypot(d[:, 0], d[:, 1])
    radius = np.sqrt((darea + area) / math.pi)
    q = area / darea
    keep = ((off <= params.centre_tolerance_px + params.centre_tolerance_rel * radius)
            & (params.area_ratio_range[0] < q) & (q < params.area_ratio_range[1]))
    centre = (c_dark[i] * darea[:, None] + c_hole * area[:, None]) / (darea + area)[:, None]
    return i[keep], j[keep], centre[keep], off[keep]


def _left_of_hole_is(ring: int, j: int, sl, light_labels, dark_labels, shift) -> bool:
    """Whether the dark pixel just left of hole ``j`` (at its leftmost column's middle pixel)
    belongs to ``ring``: a hole inside the ring's box but enclosed by something else fails."""
    x0, y0, bh = int(sl[j, _X]), int(sl[j, _Y]), int(sl[j, _H])
    rows = np.flatnonzero(light_labels[y0 : y0 + bh, x0] == j)
    return dark_labels[shift[1] + y0 + rows[rows.size // 2], shift[0] + x0 - 1] == ring


def find_candidates(mask: np.ndarray, params: DetectParams = DetectParams(), backend: str = "numpy",
                    device: str = "cpu"):
    """(CCC candidates in a dark mask, dark labels, light labels) -- see the module docstring.

    Dark components are labelled over the whole image (8-connected). On the numpy backend
    (OpenCV) light ones (4-connected) are labelled only inside the box of each dark component big
    enough to be a ring: a light component that does not touch its crop's edge is a whole
    component of the image, so the holes found are those a whole-image labelling finds, at a
    fraction of its cost; the light labels come back as an image holding each candidate hole's
    pixels (label = the hole's index + 1). On Taichi and Warp both labellings run over the whole
    image with :mod:`hpec.kernels.ccl` and a hole is a light component whose box lies strictly
    inside the ring's (the same holes); so does numpy on an image of at most
    ``WHOLE_LIGHT_PIXELS`` (a tracker's window), where one labelling costs less than one a ring
    (34k-pixel window: 1.72 vs 1.99 ms a detection, this VM)."""
    import cv2

    h, w = mask.shape
    # a small image (a tracker's window): one light labelling of the whole of it costs less than
    # one per ring crop, and finds the same holes (see the docstring)
    whole = backend != "numpy" or h * w <= WHOLE_LIGHT_PIXELS
    if backend == "numpy":
        nd, ld, sd, cd = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if whole:
            nl, ll, sl, cl = cv2.connectedComponentsWithStats(1 - mask, connectivity=4)
    else:
        from hpec.kernels import ccl

        nd, ld, sd, cd = ccl.components(mask, 8, backend=backend, device=device)
        nl, ll, sl, cl = ccl.components(1 - mask, 4, backend=backend, device=device)
    out = []
    big = np.flatnonzero((sd[:, _A] >= params.min_ring_area) & (sd[:, _W] >= 3) & (sd[:, _H] >= 3))
    big = big[big > 0]

    def candidate(d, j, centre, off, area, k):
        return Candidate(np.asarray(centre, np.float64), int(sd[d, _A]), int(area), float(off),
                         tuple(int(v) for v in sd[d, [_X, _Y, _W, _H]]), (int(d), int(k)))

    if whole:
        no_shift = np.zeros(2, np.int64)
        for i, j, centre, off in zip(*_enclosed(params, sd[big, :4], sd[big, _A], cd[big], sl, cl, no_shift)):
            d = big[i]
            if _left_of_hole_is(d, j, sl, ll, ld, no_shift):
                out.append(candidate(d, j, centre, off, sl[j, _A], j))
        return out, ld, ll
    ll = np.zeros((h, w), np.int32)
    light = 1 - mask
    for d in big:
        dx0, dy0, dbw, dbh = (int(v) for v in sd[d, :4])
        lc_, sl_, cl_ = cv2.connectedComponentsWithStats(light[dy0 : dy0 + dbh, dx0 : dx0 + dbw], connectivity=4)[1:]
        shift = np.array([dx0, dy0])  # crop -> image
        for _, j, centre, off in zip(*_enclosed(params, sd[[d], :4], sd[[d], _A], cd[[d]], sl_, cl_, shift)):
            if _left_of_hole_is(d, j, sl_, lc_, ld, shift):
                k = len(out) + 1
                ll[dy0 : dy0 + dbh, dx0 : dx0 + dbw][lc_ == j] = k
                out.append(candidate(d, j, centre, off, sl_[j, _A], k))
    return out, ld, ll


def _percentile(a: np.ndarray, q: float) -> float:
    """``numpy.percentile(a, q)`` (its default "linear" method, same rounding) by a partial
    sort: ~10x cheaper on the few hundred pixels of a marker's band."""
    n = a.size
    v = (n - 1) * (q / 100.0)
    lo = int(np.floor(v))
    hi = min(lo + 1, n - 1)
    part = np.partition(a.astype(np.float64, copy=False), [lo, hi] if hi != lo else [lo])
    x, y, t = part[lo], part[hi], v - lo
    return float(y - (y - x) * (1 - t) if t >= 0.5 else x + (y - x) * t)


def refine_centre(img: np.ndarray, cand: Candidate, dark_labels: np.ndarray, light_labels: np.ndarray,
                  reach: int = 3) -> np.ndarray:
    """Sub-pixel centre of a candidate from grey-level moments: the centroid of the darkness
    ``clip((white - I) / (white - black), 0, 1)`` over the marker (ring and hole components)
    dilated by ``reach`` pixels, which holds a blur of sigma up to ~1.5 px; ``white`` is the
    upper quartile of the dilated band (the plate next to the ring), ``black`` the 5th
    percentile of the ring. A symmetric blur keeps first moments and no threshold is involved,
    so this is the ring's (annulus') area centroid in the image, free of the threshold's bias
    (an adaptive threshold thins a ring on the side nearer a darker background)."""
    import cv2

    d, j = cand.labels
    x0, y0, x1, y1 = refine_box(cand.box, reach, img.shape)
    ring = dark_labels[y0:y1, x0:x1] == d
    inner = light_labels[y0:y1, x0:x1] == j
    region = (ring | inner).view(np.uint8)
    grown = cv2.dilate(region, _disc(reach)).view(bool)
    win = img[y0:y1, x0:x1]
    band = win[grown > region.view(bool)]  # the dilated band outside the marker
    if band.size < 4 or not ring.any():
        return cand.centre
    white = _percentile(band, 75)
    black = _percentile(win[ring], 5)
    if white - black < 8:
        return cand.centre
    dk = np.clip((white - win.astype(np.float64)) * (1.0 / (white - black)), 0, 1)
    dk[~grown] = 0.0
    mo = cv2.moments(dk)  # m00 and the first moments, in crop pixels
    return np.array([mo["m10"] / mo["m00"] + x0, mo["m01"] / mo["m00"] + y0])


def refine_box(box, reach: int, shape) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1): the pixels :func:`refine_centre` reads for a candidate's ring ``box``
    (x, y, w, h): the box grown by ``reach`` + 1 on every side, clipped to an image of ``shape``."""
    x, y, w, h = box
    H, W = shape[:2]
    return max(x - reach - 1, 0), max(y - reach - 1, 0), min(x + w + reach + 1, W), min(y + h + reach + 1, H)


@functools.lru_cache(maxsize=8)
def _disc(reach: int) -> np.ndarray:
    import cv2

    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * reach + 1, 2 * reach + 1))


def _order(key: Candidate, others) -> list | None:
    """Centres' indices in id order (key, then clockwise), or None if not a convex quadrilateral.
    On Python floats: four points cost less so than as numpy arrays."""
    c = [(float(key.centre[0]), float(key.centre[1]))] + [(float(o.centre[0]), float(o.centre[1])) for o in others]
    n = len(c)
    mx, my = sum(p[0] for p in c) / n, sum(p[1] for p in c) / n
    ang = [math.atan2(p[1] - my, p[0] - mx) for p in c]  # y down: increasing angle runs clockwise as seen
    order = sorted(range(n), key=ang.__getitem__)
    k = order.index(0)
    order = order[k:] + order[:k]
    q = [c[i] for i in order]
    e = [(q[(i + 1) % n][0] - q[i][0], q[(i + 1) % n][1] - q[i][1]) for i in range(n)]
    for i in range(n):
        en = e[(i + 1) % n]
        if not e[i][0] * en[1] - e[i][1] * en[0] > 0:
            return None
    if 0.5 * sum(q[i][0] * q[(i + 1) % n][1] - q[(i + 1) % n][0] * q[i][1] for i in range(n)) <= 0:
        return None
    return order


def _as_target(four, key_low: bool, params: DetectParams):
    """(centres (4, 2), radii (4,), members) in id order when four candidates form the target,
    else None."""
    radii = [c.radius for c in four]
    if max(radii) / min(radii) > params.size_ratio_max:
        return None
    # The key is told by its area ratio relative to the other three (blur and thresholding
    # bias all four alike): the lowest (or highest) by a clear factor, the others alike.
    q = [c.area_ratio for c in four]
    k = min(range(4), key=q.__getitem__) if key_low else max(range(4), key=q.__getitem__)
    rest = q[:k] + q[k + 1:]
    gap = min(rest) / q[k] if key_low else q[k] / max(rest)
    if gap < params.key_factor or max(rest) / min(rest) > params.key_factor:
        return None
    key, trio = four[k], [c for i, c in enumerate(four) if i != k]
    order = _order(key, trio)
    if order is None:
        return None
    members = [[key, *trio][i] for i in order]
    # the quadrilateral's sides must be a few marker radii long, not one marker's width
    c = [(float(m.centre[0]), float(m.centre[1])) for m in members]
    side = min(math.hypot(c[(i + 1) % 4][0] - c[i][0], c[(i + 1) % 4][1] - c[i][1]) for i in range(4))
    if side < 2.0 * max(radii):
        return None
    return np.array(c), np.array([m.radius for m in members]), members


def detect(image, target: Target | None = None, params: DetectParams = DetectParams(), roi=None, *,
           backend: str = "numpy", device: str = "cpu") -> Detection:
    """Find the target's four markers in a grey (or colour) uint8 image; see the module docstring.

    ``roi`` (x0, y0, x1, y1), pixels, limits the search to that window (a tracker's window
    around the last detection); centres and candidates are still in whole-image pixels.
    ``backend``/``device`` run the threshold and labelling passes there (numpy: OpenCV); the
    result is the same on every backend."""
    target = target or Target.default()
    img = grey(image)
    if roi is not None:
        H, W = img.shape
        try:
            x0, y0, x1, y1 = (int(v) for v in roi)
        except (TypeError, ValueError):
            raise ValueError(f"roi must be (x0, y0, x1, y1) pixels, got {roi!r}") from None
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, W), min(y1, H)
        if x1 - x0 < 8 or y1 - y0 < 8:
            raise ValueError(f"roi {roi!r} leaves less than 8x8 pixels of the {W}x{H} image")
        d = detect(img[y0:y1, x0:x1], target, params, backend=backend, device=device)
        off = np.array([x0, y0], np.float64)
        for c in d.candidates:
            c.centre = c.centre + off
            c.box = (c.box[0] + x0, c.box[1] + y0, c.box[2], c.box[3])
        if d.centres is not None:
            d.centres = d.centres + off
        return d
    cands, ld, ll = find_candidates(dark_mask(img, params, backend, device), params, backend, device)
    if not cands:
        return Detection("no_target", message="no concentric-circle candidate")
    if len(cands) > params.max_candidates:
        return Detection("ambiguous", candidates=cands, message=f"{len(cands)} candidates (> {params.max_candidates})")
    key_low = target.markers[0].area_ratio < target.markers[1].area_ratio
    if len(cands) < 4:
        return Detection("partial", candidates=cands, message=f"{len(cands)} of 4 markers found")
    found = [f for f in (_as_target(four, key_low, params) for four in itertools.combinations(cands, 4)) if f]
    if not found:
        # fewer than four markers of one size (a big light blob ringed by the plate's edge, say,
        # beside three real markers) is a partial view, not an inconsistent one
        r = sorted(c.radius for c in cands)
        alike = max(sum(1 for b in r if a <= b <= a * params.size_ratio_max) for a in r)
        if alike < 4:
            return Detection("partial", candidates=cands, message=f"{alike} markers of one size found, 4 needed")
        return Detection("inconsistent", candidates=cands, message="no key + 3 others form the target's quadrilateral")
    if len(found) > 1:
        return Detection("ambiguous", candidates=cands, message=f"{len(found)} consistent marker sets")
    centres, radii, members = found[0]
    refined = np.array([refine_centre(img, c, ld, ll) for c in members])
    return Detection("ok", refined, cands, radii=radii)


class MarkerTracker:
    """Detection on a running track, in four small windows, one around each marker's predicted
    centre (by default the last detection's), instead of one window around the whole target.

    Each window spans the marker's radius times ``1 + motion`` plus the refinement's reach on each
    side of the prediction. In it: the threshold (``params``' adaptive mean or fixed level,
    computed over the windows' box grown by half the adaptive block, so that inside the windows
    it is the whole frame's threshold, bit for bit), the dark and light components, the (ring,
    hole) tests of :func:`find_candidates`, of which the ring must lie strictly inside the window (a whole component of the frame) and the pair nearest the
    prediction is taken, and :func:`refine_centre`'s grey-moment centre. The four, in the
    previous detection's id order, must then pass :func:`detect`'s target tests (sizes, the key's
    area ratio, a convex quadrilateral in clockwise order from the key, sides of a few radii);
    else the status is ``inconsistent`` (or ``partial`` when a window holds no marker), and a
    tracker searches a wider window.

    ``backend="numpy"`` runs it with OpenCV, window by window; ``"warp"`` as one compiled kernel
    on the CPU (:mod:`fiducial_nav._markers_warp`, one thread a marker), the same pairs and areas
    and centres to rounding. Otsu's threshold is not offered: its level over a marker's window
    is not the frame's.
    """

    BACKENDS = ("numpy", "warp")

    def __init__(self, target: Target | None = None, params: DetectParams = DetectParams(), *, motion: float = 0.6,
                 reach: int = 3, backend: str = "numpy", device: str = "cpu"):
        if backend not in self.BACKENDS:
            raise ValueError(f"marker-window backend must be one of {', '.join(self.BACKENDS)}, got {backend!r}")
        if params.threshold == "otsu":
            raise ValueError("marker windows need the adaptive or a fixed threshold, not Otsu's (a window's level is not the frame's)")
        if not (isinstance(motion, (int, float)) and math.isfinite(motion) and motion >= 0):
            raise ValueError(f"motion must be a finite number >= 0 (marker radii a frame), got {motion!r}")
        if isinstance(reach, bool) or not isinstance(reach, int) or not 1 <= reach <= 8:
            raise ValueError(f"reach must be a whole number of pixels in 1..8, got {reach!r}")
        if device != "cpu":
            raise ValueError(f"marker windows run on the CPU only, got device {device!r}")
        self.target = target or Target.default()
        self.params, self.motion, self.reach, self.backend = params, float(motion), reach, backend
        self._key_low = self.target.markers[0].area_ratio < self.target.markers[1].area_ratio
        self._plan = None

    def windows(self, shape, centres, radii) -> np.ndarray:
        """(4, 4) int windows x0, y0, x1, y1 (clipped to the image) around ``centres`` (4, 2)."""
        H, W = shape[:2]
        half = np.asarray(radii, np.float64) * (1 + self.motion) + self.reach + 2
        c = np.asarray(centres, np.float64)
        lo = np.floor(c - half[:, None]).astype(np.int64)
        hi = np.ceil(c + half[:, None]).astype(np.int64) + 1
        lo, hi = np.maximum(lo, 0), np.minimum(hi, [W, H])
        return np.concatenate([lo, hi], axis=1).astype(np.int32)

    def threshold_box(self, shape, boxes) -> tuple[int, int, int, int]:
        """(u0, v0, u1, v1): where the threshold is computed for ``boxes`` (:meth:`windows`): their
        box grown by the adaptive block's half (clipped to the image, whose border OpenCV
        replicates as it does for the frame), so that inside the windows the mask is the whole
        frame's, bit for bit."""
        g = self.params.block // 2 if isinstance(self.params.threshold, str) else 0
        H, W = shape[:2]
        b = np.asarray(boxes)
        return (max(int(b[:, 0].min()) - g, 0), max(int(b[:, 1].min()) - g, 0),
                min(int(b[:, 2].max()) + g, W), min(int(b[:, 3].max()) + g, H))

    def detect(self, image, previous: Detection, predicted=None) -> Detection:
        """The target near ``previous`` (an ``ok`` detection: its radii size the windows);
        ``predicted`` (4, 2) pixels centres the windows instead of the previous centres."""
        img = grey(image)
        if not isinstance(previous, Detection) or not previous.ok:
            raise ValueError("previous must be an 'ok' Detection (the last frame's)")
        pred = previous.centres if predicted is None else np.asarray(predicted, np.float64)
        if pred.shape != (4, 2) or not np.isfinite(pred).all():
            raise ValueError(f"predicted must be 4 finite pixel positions (4, 2), got shape {pred.shape}")
        boxes = self.windows(img.shape, pred, previous.radii)
        if np.any(boxes[:, 2] - boxes[:, 0] < 8) or np.any(boxes[:, 3] - boxes[:, 1] < 8):
            return Detection("partial", message="a marker's window leaves the image")
        rows = self._run(img, boxes, pred)
        missing = [m for m in range(4) if not rows[m][0]]
        if missing:
            return Detection("partial", message=f"no marker in the window of marker {', '.join(map(str, missing))}")
        four = [Candidate(np.array(r[3:5]), int(r[5]), int(r[6]), float(r[7]), tuple(int(v) for v in r[8:12]))
                for r in rows]
        t = _as_target(four, self._key_low, self.params)
        if t is None or any(a is not b for a, b in zip(t[2], four)):
            return Detection("inconsistent", candidates=four, message="the windows' markers do not form the target in id order")
        return Detection("ok", np.array([r[1:3] for r in rows]), four, radii=t[1])

    def _run(self, img, boxes, pred) -> list:
        """Per marker: [found, centre x, y, candidate centre x, y, ring area, hole area, offset,
        ring box x, y, w, h, pairs] in image pixels (the kernel's row layout)."""
        windows = [img[y0:y1, x0:x1] for x0, y0, x1, y1 in boxes.tolist()]
        u0, v0, u1, v1 = self.threshold_box(img.shape, boxes)
        frame_mask = dark_mask(img[v0:v1, u0:u1], self.params)
        masks = [frame_mask[y0 - v0:y1 - v0, x0 - u0:x1 - u0] for x0, y0, x1, y1 in boxes.tolist()]
        if self.backend == "warp":
            need = max(w.size for w in windows)
            if self._plan is None or self._plan.capacity < need:
                self._plan = self._make_plan(1 << max(need - 1, 1).bit_length())
            return self._plan.run(windows, masks, boxes, pred).tolist()
        return [self._window_numpy(w, k, b, p) for w, k, b, p in zip(windows, masks, boxes.tolist(), pred)]

    def _make_plan(self, capacity: int):
        from fiducial_nav import _markers_warp
        from hpec import backends

        p = self.params
        par = np.array([p.min_ring_area, p.min_hole_area, p.centre_tolerance_px, p.centre_tolerance_rel,
                        p.area_ratio_range[0], p.area_ratio_range[1], self.reach], np.float64)
        return _markers_warp.MarkerPlan(backends.get_runtime("warp", "cpu"), par, _row_halfwidths(self.reach), capacity)

    def _window_numpy(self, sub, mask, box, pred) -> list:
        x0, y0 = box[:2]
        cands, ld, ll = find_candidates(mask, self.params)
        h, w = sub.shape
        inside = [c for c in cands if c.box[0] > 0 and c.box[1] > 0 and c.box[0] + c.box[2] < w and c.box[1] + c.box[3] < h]
        row = [0.0] * 16
        row[15] = float(len(inside))
        if not inside:
            return row
        p = np.asarray(pred, np.float64) - (x0, y0)
        best = min(inside, key=lambda c: float(np.sum((c.centre - p) ** 2)))
        centre = refine_centre(sub, best, ld, ll, self.reach)
        bx, by, bw, bh = best.box
        row[:12] = [1.0, centre[0] + x0, centre[1] + y0, best.centre[0] + x0, best.centre[1] + y0, best.ring_area,
                    best.hole_area, best.offset, bx + x0, by + y0, bw, bh]
        return row


@functools.lru_cache(maxsize=8)
def _row_halfwidths(reach: int) -> np.ndarray:
    """Half-widths of :func:`_disc`'s rows (the element is symmetric and convex, each row one run)."""
    e = _disc(reach)
    hw = []
    for row in e:
        on = np.flatnonzero(row)
        assert on.size and on[0] + on[-1] == 2 * reach and on.size == on[-1] - on[0] + 1, e
        hw.append(reach - int(on[0]))
    return np.array(hw, np.int32)
