"""The planar fiducial target: four concentric contrasting circles (CCC) on a white plate.

Each marker is a black disc of radius ``outer_radius`` with a white disc of radius
``inner_radius`` at its centre, so an image shows a dark ring around a light blob with (nearly)
the same centroid. The four markers sit on the corners of a rectangle, which alone leaves a
2-fold ambiguity (4-fold for a square). It is removed by a **key marker**: marker 0 has a
different ring ratio ``rho = inner_radius / outer_radius`` from markers 1-3, which share one.
Detection measures rho through the area ratio of the light blob to the dark ring,
``rho² / (1 - rho²)``, which an affine map keeps exactly and a perspective map closely for
markers small against their distance. The default ratios 0.40 (key) and 0.65 give area ratios
0.19 and 0.73, a factor of 3.8 apart, so an error of up to x1.9 in a measured ratio still
classes a marker right. The other three follow from the key by their cyclic order: a camera
always sees the printed face, so the image keeps the print's orientation (markers 0, 1, 2, 3
run clockwise as drawn, x right and y down), and going clockwise around the four image
centres from the key gives markers 1, 2, 3.

Sizes: at 0.3 m with a 600 px focal length the default plate spans 560 x 460 px of a
640 x 480 image; at 3 m a marker's outer radius is 6 px, its key's light blob 2.4 px and the
others' dark ring 2.1 px wide.

Frame (metres): x right and y down on the print as drawn, z = 0 on the plate and +z into it,
away from a camera that faces the print; so with the pose R = I, t = (0, 0, d) a camera sees
the print as drawn, like an image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np


def _succ(a: np.ndarray, axis: int = 0) -> np.ndarray:
    """``np.roll(a, -1, axis)`` (each element's successor along ``axis``, cyclically) at a fifth
    of its cost on the few vertices of a polygon."""
    head = (slice(None),) * (axis % a.ndim)
    return np.concatenate((a[head + (slice(1, None),)], a[head + (slice(None, 1),)]), axis)


def _signed_area(c: np.ndarray) -> float:
    """Shoelace area of a polygon (x right, y down): positive when it runs clockwise as seen."""
    x, y = c[:, 0], c[:, 1]
    return 0.5 * float(np.sum(x * _succ(y) - _succ(x) * y))


@dataclass(frozen=True)
class Marker:
    """One CCC marker: id, centre (x, y) on the plate, outer and inner radius (metres)."""

    id: int
    x: float
    y: float
    outer_radius: float
    inner_radius: float

    @property
    def ratio(self) -> float:
        return self.inner_radius / self.outer_radius

    @property
    def area_ratio(self) -> float:
        """Light blob area over dark ring area."""
        r2 = self.ratio**2
        return r2 / (1 - r2)


@dataclass(frozen=True)
class Target:
    """Four markers and the white plate (half-widths ``plate_x``, ``plate_y``, metres) they sit on."""

    markers: tuple[Marker, ...]
    plate_x: float
    plate_y: float
    name: str = "ccc4"

    def __post_init__(self):
        ms = tuple(self.markers)
        if len(ms) != 4:
            raise ValueError(f"a target has 4 markers, got {len(ms)}")
        if sorted(m.id for m in ms) != [0, 1, 2, 3]:
            raise ValueError(f"marker ids must be 0, 1, 2, 3, got {[m.id for m in ms]}")
        for m in ms:
            vals = (m.x, m.y, m.outer_radius, m.inner_radius)
            if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
                raise ValueError(f"marker {m.id}: centre and radii must be finite numbers")
            if not 0 < m.inner_radius < m.outer_radius:
                raise ValueError(f"marker {m.id}: need 0 < inner_radius < outer_radius, got {m.inner_radius}, "
                                 f"{m.outer_radius}")
            if abs(m.x) + m.outer_radius > self.plate_x or abs(m.y) + m.outer_radius > self.plate_y:
                raise ValueError(f"marker {m.id} does not fit on the plate")
        ms = tuple(sorted(ms, key=lambda m: m.id))
        others = [m.ratio for m in ms[1:]]
        if max(others) - min(others) > 1e-9:
            raise ValueError(f"markers 1-3 must share one ring ratio, got {others}")
        q = ms[0].area_ratio / ms[1].area_ratio
        if max(q, 1 / q) < 1.5:
            raise ValueError("the key marker's area ratio must differ from the others' by a factor of 1.5 or more")
        c = np.array([[m.x, m.y] for m in ms])
        gaps = np.linalg.norm(c[:, None] - c[None], axis=2) + np.eye(4) * 1e9
        if np.any(gaps < 2 * max(m.outer_radius for m in ms)):
            raise ValueError("markers overlap")
        if _signed_area(c) <= 0:
            raise ValueError("markers 0, 1, 2, 3 must run clockwise as drawn (x right, y down) around a convex "
                             "quadrilateral")
        object.__setattr__(self, "markers", ms)

    @classmethod
    def default(cls) -> "Target":
        """Markers on a 16 x 11 cm rectangle (centres x +-8, y +-5.5 cm), outer radius 3 cm,
        ring ratios 0.40 (key, top left as drawn) and 0.65, on a 28 x 23 cm plate (a white
        border of one outer radius, so blur never joins a ring to the background)."""
        sx, sy, r = 0.08, 0.055, 0.03
        xy = ((-sx, -sy), (sx, -sy), (sx, sy), (-sx, sy))
        ratios = (0.40, 0.65, 0.65, 0.65)
        return cls(tuple(Marker(i, x, y, r, r * q) for i, ((x, y), q) in enumerate(zip(xy, ratios))), 0.14, 0.115)

    @property
    def points(self) -> np.ndarray:
        """Marker centres (4, 3) in the target frame (z = 0), in id order."""
        return np.array([[m.x, m.y, 0.0] for m in self.markers])

    def is_key(self, area_ratio) -> np.ndarray:
        """Whether measured area ratios are nearer (in log) the key marker's than the others'."""
        a = np.log(np.asarray(area_ratio, np.float64))
        return np.abs(a - math.log(self.markers[0].area_ratio)) < np.abs(a - math.log(self.markers[1].area_ratio))

    # ------------------------------------------------------------------ files

    def to_dict(self) -> dict:
        return {"name": self.name, "units": "m", "plate_half_width": [self.plate_x, self.plate_y],
                "markers": [{"id": m.id, "x": m.x, "y": m.y, "outer_radius": m.outer_radius,
                             "inner_radius": m.inner_radius} for m in self.markers]}

    def save(self, path) -> None:
        import yaml

        Path(path).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))

    @classmethod
    def load(cls, path) -> "Target":
        import yaml

        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"target file not found: {p}")
        try:
            d = yaml.safe_load(p.read_text())
            if d.get("units", "m") != "m":
                raise ValueError(f"units must be m, got {d.get('units')!r}")
            ms = tuple(Marker(int(m["id"]), float(m["x"]), float(m["y"]), float(m["outer_radius"]),
                              float(m["inner_radius"])) for m in d["markers"])
            px, py = (float(v) for v in d["plate_half_width"])
        except (yaml.YAMLError, AttributeError, KeyError, TypeError) as e:
            raise ValueError(f"{p}: not a target file ({type(e).__name__}: {e})") from None
        return cls(ms, px, py, str(d.get("name", "ccc4")))

    # ------------------------------------------------------------------ printing

    def albedo(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Reflectance (0 black, 1 white; NaN off the plate) at target-plane points."""
        a = np.where((np.abs(x) <= self.plate_x) & (np.abs(y) <= self.plate_y), 1.0, np.nan)
        for m in self.markers:
            r2 = (x - m.x) ** 2 + (y - m.y) ** 2
            a = np.where((r2 <= m.outer_radius**2) & (r2 > m.inner_radius**2), 0.0, a)
        return a

    def svg(self) -> str:
        """A printable SVG at true size (millimetres), x right and y down."""
        mm = 1000.0
        w, h = 2 * self.plate_x * mm, 2 * self.plate_y * mm
        out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w:.3f}mm" height="{h:.3f}mm" '
               f'viewBox="0 0 {w:.3f} {h:.3f}">', f'<rect width="{w:.3f}" height="{h:.3f}" fill="white"/>']
        for m in self.markers:
            cx, cy = (m.x + self.plate_x) * mm, (m.y + self.plate_y) * mm
            out.append(f'<circle cx="{cx:.3f}" cy="{cy:.3f}" r="{m.outer_radius * mm:.3f}" fill="black"/>')
            out.append(f'<circle cx="{cx:.3f}" cy="{cy:.3f}" r="{m.inner_radius * mm:.3f}" fill="white"/>')
        out.append("</svg>")
        return "\n".join(out) + "\n"

    def raster(self, dpi: float = 300, supersample: int = 4) -> np.ndarray:
        """uint8 image of the plate at ``dpi``, anti-aliased by ``supersample``² samples a pixel."""
        if not (dpi > 0 and math.isfinite(dpi)):
            raise ValueError(f"dpi must be positive, got {dpi!r}")
        px = 0.0254 / dpi
        w, h = int(round(2 * self.plate_x / px)), int(round(2 * self.plate_y / px))
        s = supersample
        u = (np.arange(w * s) + 0.5) / s * px - self.plate_x
        v = (np.arange(h * s) + 0.5) / s * px - self.plate_y
        a = self.albedo(u[None, :], v[:, None])
        a = np.nan_to_num(a, nan=1.0).reshape(h, s, w, s).mean(axis=(1, 3))
        return np.round(a * 255).astype(np.uint8)

    def save_printable(self, stem, dpi: float = 300) -> tuple[Path, Path]:
        """Write ``stem.svg`` and ``stem.png`` (with its DPI recorded); returns both paths."""
        import cv2

        stem = Path(stem)
        svg, png = stem.with_suffix(".svg"), stem.with_suffix(".png")
        svg.write_text(self.svg())
        if not cv2.imwrite(str(png), self.raster(dpi)):
            raise OSError(f"could not write {png}")
        return svg, png
