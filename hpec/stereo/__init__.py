"""Dense stereo matching: ``match(left, right, ...)`` on numpy, Taichi or Warp.

Methods: ``"sgm"`` (Semi-Global Matching, :class:`SGMParams`, defaults as libSGM) and ``"bm"``
(SAD block matching, :class:`BMParams`, defaults as OpenCV's StereoBM). Output is float32
disparity of the left view in pixels, NaN where invalid.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from hpec import backends
from hpec.kernels import bm, sgm
from hpec.kernels._checks import check_count
from hpec.kernels.bm import BMParams
from hpec.kernels.bm._numpy import worst_term
from hpec.kernels.sgm import DISP_SCALE, SGMParams

__all__ = ["match", "match_plan", "to_grey", "SGMParams", "BMParams", "METHODS", "disparity_from_fixed", "make_plan", "check_range"]

METHODS = ("sgm", "bm")
_PARAMS = {"sgm": SGMParams, "bm": BMParams}


def make_plan(method: str, shape, min_d: int, num_d: int, params, *, backend: str = "numpy", device: str = "cpu"):
    """A plan (upload / run / fetch) of ``method`` for images of ``shape`` on (backend, device)."""
    module = {"sgm": sgm, "bm": bm}[method]
    return module.make_plan(shape, min_d, num_d, params, backend=backend, device=device)
_PLANS: OrderedDict = OrderedDict()
_MAX_PLANS = 4


def to_grey(img, name: str = "image") -> np.ndarray:
    """Grey uint8/uint16 (H, W) from grey or RGB/RGBA input, checked.

    Raises:
        TypeError: not an array, or a dtype other than uint8/uint16.
        ValueError: empty, or not (H, W), (H, W, 1), (H, W, 3) or (H, W, 4).
    """
    import cv2

    if not isinstance(img, np.ndarray):
        raise TypeError(f"{name} must be a numpy array, got {type(img).__name__}")
    if img.dtype not in (np.uint8, np.uint16):
        hint = " (float images, with their possible NaN/inf, are not accepted)" if img.dtype.kind == "f" else ""
        raise TypeError(f"{name} must be uint8 or uint16, got {img.dtype}{hint}")
    if img.size == 0:
        raise ValueError(f"{name} must not be empty, got shape {img.shape}")
    if img.ndim == 2:
        return np.ascontiguousarray(img)
    if img.ndim == 3 and img.shape[2] in (1, 3, 4):
        if img.shape[2] == 1:
            return np.ascontiguousarray(img[..., 0])
        code = cv2.COLOR_RGB2GRAY if img.shape[2] == 3 else cv2.COLOR_RGBA2GRAY
        return cv2.cvtColor(np.ascontiguousarray(img), code)
    raise ValueError(f"{name} must be 2-D (H, W) or 3-D (H, W, 1|3|4), got shape {img.shape}")


def disparity_from_fixed(disp16: np.ndarray, min_disparity: int) -> np.ndarray:
    """float32 pixels from 1/16-px fixed point; the invalid code becomes NaN."""
    out = disp16.astype(np.float32) / np.float32(DISP_SCALE)
    out[disp16 == (min_disparity - 1) * DISP_SCALE] = np.nan
    return out


def match(
    left,
    right,
    *,
    method: str = "sgm",
    num_disparities: int,
    min_disparity: int = 0,
    params: SGMParams | None = None,
    backend: str = "numpy",
    device: str = "cpu",
) -> np.ndarray:
    """Disparity of the left view (the arguments of :func:`match_plan`).

    Returns:
        float32 (H, W), pixels, NaN where invalid.
    """
    plan = match_plan(left, right, method=method, num_disparities=num_disparities, min_disparity=min_disparity,
                      params=params, backend=backend, device=device)
    return disparity_from_fixed(plan.fetch(), int(min_disparity))


def check_range(width: int, min_disparity, num_disparities) -> tuple[int, int]:
    """(min_disparity, num_disparities) checked against an image ``width`` pixels wide:
    integers, 1 <= num_disparities < width and |min_disparity| < width."""
    num_d = check_count("num_disparities", num_disparities, minimum=1)
    if num_d >= width:
        raise ValueError(f"num_disparities must be < image width {width}, got {num_d}")
    min_d = check_count("min_disparity", min_disparity, minimum=-(2**31))
    if abs(min_d) >= width:
        raise ValueError(f"min_disparity must lie within (-{width}, {width}), got {min_d}")
    return min_d, num_d


def match_plan(
    left,
    right,
    *,
    method: str = "sgm",
    num_disparities: int,
    min_disparity: int = 0,
    params: SGMParams | None = None,
    backend: str = "numpy",
    device: str = "cpu",
):
    """Match the pair and return the plan that did it, its int16 disparity (1/16 px, the
    invalid code ``(min_disparity - 1) * 16``) still on the device: ``plan.device_disparity()``
    (a Taichi ndarray / Warp array; numpy's is a host array), ``plan.fetch()`` to read it.
    Plans are kept per (method, backend, device, shape, range, params) and reused: the next
    call with the same key overwrites this one's output.

    Args:
        left, right: rectified images, uint8 or uint16, grey (H, W) or colour (H, W, 3|4, RGB
            order; converted with OpenCV's RGB2GRAY); same shape.
        method: ``"sgm"`` or ``"bm"``.
        num_disparities: how many disparities to search, 1 <= n < width.
        min_disparity: first disparity; the range is [min, min + n).
        params: :class:`SGMParams` for sgm (defaults as libSGM), :class:`BMParams` for bm
            (defaults as OpenCV StereoBM).
        backend, device: where to run (see :mod:`hpec.backends`); never falls back.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    backend = backends.check_backend(backend)
    device = backends.normalize_device(device)
    kind = _PARAMS[method]
    params = kind() if params is None else params
    if not isinstance(params, kind):
        raise TypeError(f"params for method {method!r} must be {kind.__name__}, got {type(params).__name__}")
    gl, gr = to_grey(left, "left"), to_grey(right, "right")
    if gl.shape != gr.shape:
        raise ValueError(f"left and right must have the same shape, got {gl.shape} and {gr.shape}")
    if gl.dtype != gr.dtype:
        raise TypeError(f"left and right must have the same dtype, got {gl.dtype} and {gr.dtype}")
    min_d, num_d = check_range(gl.shape[1], min_disparity, num_disparities)
    if method == "sgm" and params.cost != "census" and gl.dtype != np.uint8:
        raise TypeError(f"SGM cost {params.cost!r} needs uint8 images, got {gl.dtype}; use census for uint16")
    if method == "bm":
        worst = worst_term(params, gl.dtype)
        if params.block_size**2 * worst >= 2**31:
            raise ValueError(f"block_size {params.block_size} with unfiltered {gl.dtype} input overflows int32 window sums")
    key = (method, backend, device, gl.shape, min_d, num_d, params)
    plan = _PLANS.pop(key, None) or make_plan(method, gl.shape, min_d, num_d, params, backend=backend, device=device)
    _PLANS[key] = plan
    while len(_PLANS) > _MAX_PLANS:
        _PLANS.popitem(last=False)
    plan.upload(gl, gr)
    plan.run()
    return plan
