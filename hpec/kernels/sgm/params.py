"""Parameters of Semi-Global Matching; defaults follow libSGM 3.1.0 (census 9x7, P1 10, P2 120,
uniqueness 0.95, left-right check with 1 px tolerance, subpixel on, 3x3 median)."""

from __future__ import annotations

from dataclasses import dataclass

PATHS = {
    4: ((0, 1), (0, -1), (1, 0), (-1, 0)),
    8: ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1)),
}
DISP_SCALE = 16  # fixed-point disparity: 1/16 px, as OpenCV's
COSTS = ("census", "ad", "bt")


@dataclass(frozen=True)
class SGMParams:
    """SGM settings (Hirschmüller 2008, census cost as in libSGM).

    Attributes:
        cost: matching cost: ``"census"`` (Hamming distance of census codes, libSGM),
            ``"ad"`` (absolute intensity difference) or ``"bt"`` (Birchfield-Tomasi's
            sampling-insensitive difference, rounded half up); AD and BT are capped at 255 and
            need uint8 images. P1 and P2 should be scaled to the cost's range.
        census_width, census_height: odd census window (9x7 as libSGM; 5x5 also common).
        p1, p2: penalties for a 1-level and a larger disparity step along a path.
        adaptive_p2: divide P2 by the intensity step along the path (``max(p1, p2 // |dI|)``).
        paths: 4 (horizontal and vertical) or 8 (plus diagonals).
        uniqueness: a pixel is kept when ``best <= uniqueness * second best`` (the second best
            taken away from best +-1); 1.0 keeps every pixel.
        subpixel: parabolic refinement to 1/16 px on the summed costs.
        lr_check: left-right consistency by the diagonal search in the summed cost volume
            (the right view's winner at each right pixel, no second aggregation).
        lr_max_diff: largest accepted |d_left - d_right| in whole pixels.
        median: 3x3 median of the fixed-point disparity (invalid pixels take part, as in OpenCV).
    """

    cost: str = "census"
    census_width: int = 9
    census_height: int = 7
    p1: int = 10
    p2: int = 120
    adaptive_p2: bool = False
    paths: int = 8
    uniqueness: float = 0.95
    subpixel: bool = True
    lr_check: bool = True
    lr_max_diff: int = 1
    median: bool = True

    def __post_init__(self):
        if self.cost not in COSTS:
            raise ValueError(f"cost must be one of {', '.join(COSTS)}, got {self.cost!r}")
        for name in ("census_width", "census_height"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 3 or v % 2 == 0:
                raise ValueError(f"{name} must be an odd integer >= 3, got {v!r}")
        if self.census_width * self.census_height - 1 > 64:
            raise ValueError(
                f"census window {self.census_width}x{self.census_height} has more than 64 comparisons (at most 9x7)"
            )
        if not isinstance(self.p1, int) or not isinstance(self.p2, int) or not (0 <= self.p1 <= self.p2 <= 4000):
            raise ValueError(f"penalties must be integers with 0 <= p1 <= p2 <= 4000, got p1={self.p1!r}, p2={self.p2!r}")
        if self.paths not in PATHS:
            raise ValueError(f"paths must be 4 or 8, got {self.paths!r}")
        if not (isinstance(self.uniqueness, (int, float)) and 0 < self.uniqueness <= 1):
            raise ValueError(f"uniqueness must be in (0, 1], got {self.uniqueness!r}")
        if not isinstance(self.lr_max_diff, int) or self.lr_max_diff < 0:
            raise ValueError(f"lr_max_diff must be an integer >= 0, got {self.lr_max_diff!r}")

    @property
    def census_bits(self) -> int:
        return self.census_width * self.census_height - 1

    @property
    def worst_cost(self) -> int:
        """The cost where the right pixel falls outside the image (the largest possible)."""
        return self.census_bits if self.cost == "census" else 255

    @property
    def path_cost_max(self) -> int:
        """The largest aggregated cost one path can hold, L <= C + P2 (<= 255 + 4000: a uint16
        always fits; uint8 for census 9x7 and P2 <= 193)."""
        return self.worst_cost + self.p2

    @property
    def summed_cost_max(self) -> int:
        """The largest summed cost, every path at its largest (8 paths of census 9x7 at the
        default P2: 1,464, an int16 holds it)."""
        return len(PATHS[self.paths]) * self.path_cost_max

    @property
    def uniqueness_x10000(self) -> int:
        """The ratio as an integer, so every backend takes the same decision."""
        return int(round(self.uniqueness * 10000))
