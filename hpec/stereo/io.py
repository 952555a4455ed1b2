"""Reading images and writing disparity maps: PFM (float, NaN kept), 16-bit PNG (x16, 0 =
invalid, as OpenCV's fixed point) and a colour-mapped preview PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def read_image(path: str | Path) -> np.ndarray:
    """An image as uint8/uint16, grey or RGB. Raises FileNotFoundError / ValueError naming the file."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"image not found: {path}")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError(f"cannot decode image {path} (not a format OpenCV reads)")
    if img.ndim == 3 and img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    elif img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGBA)
    return img


def write_pfm(path: str | Path, disp: np.ndarray) -> None:
    """Grey PFM, little-endian, rows bottom to top as the format says; NaN stays NaN."""
    disp = np.asarray(disp, np.float32)
    if disp.ndim != 2:
        raise ValueError(f"disparity must be 2-D, got shape {disp.shape}")
    h, w = disp.shape
    with open(path, "wb") as f:
        f.write(f"Pf\n{w} {h}\n-1.0\n".encode())
        f.write(np.flipud(disp).astype("<f4").tobytes())


def read_pfm(path: str | Path) -> np.ndarray:
    with open(path, "rb") as f:
        kind = f.readline().strip()
        if kind != b"Pf":
            raise ValueError(f"{path}: not a grey PFM file (header {kind!r})")
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        data = np.frombuffer(f.read(w * h * 4), dtype="<f4" if scale < 0 else ">f4")
    if data.size != w * h:
        raise ValueError(f"{path}: truncated PFM ({data.size} of {w * h} values)")
    return np.flipud(data.reshape(h, w)).astype(np.float32)


def write_png16(path: str | Path, disp: np.ndarray) -> None:
    """16-bit PNG of disparity x 16 (OpenCV's fixed point); invalid and negative pixels are 0."""
    import cv2

    d = np.nan_to_num(np.asarray(disp, np.float32) * 16, nan=0.0)
    if (d > 65535).any():
        raise ValueError("disparity above 4095.9 px does not fit a 16-bit PNG at x16")
    if not cv2.imwrite(str(path), np.clip(np.rint(d), 0, 65535).astype(np.uint16)):
        raise OSError(f"could not write {path}")


def write_preview(path: str | Path, disp: np.ndarray, max_disparity: float | None = None) -> None:
    """Colour-mapped PNG (turbo), invalid pixels black."""
    import cv2

    d = np.asarray(disp, np.float32)
    valid = np.isfinite(d)
    top = max_disparity or (float(d[valid].max()) if valid.any() else 1.0)
    grey = np.zeros(d.shape, np.uint8)
    grey[valid] = np.clip(d[valid] / max(top, 1e-6) * 255, 0, 255).astype(np.uint8)
    rgb = cv2.applyColorMap(grey, cv2.COLORMAP_TURBO)
    rgb[~valid] = 0
    if not cv2.imwrite(str(path), rgb):
        raise OSError(f"could not write {path}")
