"""A capture's rows behind a live picture, thinned evenly as the capture grows."""

import numpy as np
from numpy.typing import NDArray

MAX_KEPT = 20_000  # rows behind a live picture: a few ms a redraw at any capture length


class ThinnedRows:
    """Every `stride`-th row of a capture, the stride doubling each time more than `max_kept`
    would be kept: a live picture costs the same at any length, and early rows count as much
    as late ones (its first half by count is the capture's first half in time, as the drift
    check takes it; thinning only the history, and keeping each new block whole, gave the
    newest rows the most say)."""

    def __init__(self, width: int, max_kept: int = MAX_KEPT) -> None:
        self.rows = np.empty((0, width))
        self.max_kept = max_kept
        self.stride = 1
        self.seen = 0  # rows given, kept or not

    def add(self, block: NDArray[np.float64]) -> None:
        """The next rows (n, width) of the capture."""
        first = -self.seen % self.stride  # the block's first row whose index the stride divides
        self.rows = np.vstack([self.rows, block[first :: self.stride]])
        self.seen += len(block)
        while len(self.rows) > self.max_kept:
            self.rows = self.rows[::2]
            self.stride *= 2
