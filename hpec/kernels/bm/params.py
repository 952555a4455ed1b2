"""Parameters of SAD block matching; defaults follow OpenCV's StereoBM (blockSize 21, x-Sobel
prefilter with cap 31, texture threshold 10, uniqueness ratio 15, left-right check off
(disp12MaxDiff -1)); subpixel as OpenCV's, to 1/16 px."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class BMParams:
    """Block-matching settings.

    Attributes:
        block_size: odd SAD window side (OpenCV: 21; the anchors use 9).
        prefilter: ``"xsobel"`` (x-derivative clipped to +-cap, shifted to [0, 2 cap]) or ``"none"``.
        prefilter_cap: the clip of the x-Sobel response.
        texture_threshold: a pixel whose window sum of |x-Sobel| is below this is invalid (0: off;
            used with the x-Sobel prefilter only).
        uniqueness_ratio: invalid when a disparity away from the winner +-1 has
            SAD <= min + min * ratio / 100 (0: off).
        lr_max_diff: left-right check tolerance in px (diagonal search in the SAD volume); < 0: off.
        subpixel: parabolic refinement to 1/16 px.
    """

    block_size: int = 21
    prefilter: str = "xsobel"
    prefilter_cap: int = 31
    texture_threshold: int = 10
    uniqueness_ratio: int = 15
    lr_max_diff: int = -1
    subpixel: bool = True

    def __post_init__(self):
        if not isinstance(self.block_size, int) or self.block_size < 3 or self.block_size % 2 == 0 or self.block_size > 255:
            raise ValueError(f"block_size must be an odd integer in [3, 255], got {self.block_size!r}")
        if self.prefilter not in ("xsobel", "none"):
            raise ValueError(f"prefilter must be 'xsobel' or 'none', got {self.prefilter!r}")
        if not isinstance(self.prefilter_cap, int) or not 1 <= self.prefilter_cap <= 63:
            raise ValueError(f"prefilter_cap must be an integer in [1, 63], got {self.prefilter_cap!r}")
        for name in ("texture_threshold", "uniqueness_ratio"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
        if not isinstance(self.lr_max_diff, int):
            raise ValueError(f"lr_max_diff must be an integer (< 0 turns the check off), got {self.lr_max_diff!r}")

    @property
    def radius(self) -> int:
        return self.block_size // 2
