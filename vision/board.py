"""The chessboard marker: pattern size, tile length and its model points.

Board frame (used by every pose in :mod:`vision`): origin at corner 0 of OpenCV's
ordering after :func:`vision.detect.canonical_order`, x along the ``cols`` direction
(the 9 corners of a row), y along the rows, z = x cross y (out of the board).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import VisionInputError


@dataclass(frozen=True)
class Board:
    """A chessboard of ``cols`` x ``rows`` inner corners.

    Parameters
    ----------
    cols : int
        Inner corners per row (9 for the paper's board).
    rows : int
        Inner corners per column (6).
    square_m : float, m
        Tile (square) length as believed by the user; a mis-measured value scales
        every reconstructed length (the paper's 1190 um over 7 cm).
    """

    cols: int = 9
    rows: int = 6
    square_m: float = 0.01

    def __post_init__(self):
        for name in ("cols", "rows"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 2:
                raise VisionInputError(f"board {name}: expected an integer >= 2, found {v!r}")
        if not (np.isfinite(self.square_m) and self.square_m > 0):
            raise VisionInputError(
                f"board square_m: expected a tile length > 0 m, found {self.square_m!r}")

    @property
    def pattern_size(self) -> tuple[int, int]:
        """(cols, rows), as OpenCV's ``patternSize``."""
        return (int(self.cols), int(self.rows))

    @property
    def n_corners(self) -> int:
        return int(self.cols * self.rows)

    def object_points(self) -> np.ndarray:
        """Corner positions in the board frame.

        Returns
        -------
        ndarray, shape (cols*rows, 3), float32, m
            Row-major in OpenCV's order: point k = (k % cols, k // cols, 0) * square_m.
        """
        j, i = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        P = np.stack([j.ravel(), i.ravel(), np.zeros(self.n_corners)], axis=1)
        return (P * self.square_m).astype(np.float32)

    def centre_offset(self) -> np.ndarray:
        """Centre of the corner grid in the board frame, shape (3,), m."""
        return np.array([(self.cols - 1) / 2, (self.rows - 1) / 2, 0.0]) * self.square_m

    def with_square(self, square_m: float) -> "Board":
        return Board(self.cols, self.rows, square_m)


def parse_pattern(text: str) -> tuple[int, int]:
    """Parse a pattern size such as ``"9x6"`` into (cols, rows).

    >>> parse_pattern("9x6")
    (9, 6)
    """
    try:
        a, b = str(text).lower().split("x")
        cols, rows = int(a), int(b)
    except ValueError:
        raise VisionInputError(
            f"pattern: expected inner corners as COLSxROWS such as '9x6', found {text!r}") from None
    if cols < 2 or rows < 2:
        raise VisionInputError(f"pattern: expected at least 2x2 inner corners, found {text!r}")
    return cols, rows
