"""The rows behind a live picture: every stride-th row of the capture, evenly, at any length."""

import numpy as np

from tumblecal.algorithms.thinned import MAX_KEPT, ThinnedRows


def test_blocks_of_any_size_keep_every_stride_th_row_of_the_whole_capture() -> None:
    rng = np.random.default_rng(6)
    rows = np.column_stack([np.arange(5 * MAX_KEPT + 17.0), rng.normal(size=5 * MAX_KEPT + 17)])
    thinned = ThinnedRows(2)
    cuts = np.cumsum(rng.integers(1, 900, size=len(rows)))
    for block in np.split(rows, cuts[cuts < len(rows)]):
        thinned.add(block)
        assert len(thinned.rows) <= MAX_KEPT
    assert thinned.seen == len(rows)
    assert thinned.stride == 8  # 105,017 rows: 13,128 of them one in eight, over 20,000 in four
    np.testing.assert_array_equal(thinned.rows, rows[:: thinned.stride])


def test_a_short_capture_keeps_every_row() -> None:
    thinned = ThinnedRows(1)
    thinned.add(np.arange(10.0)[:, None])
    thinned.add(np.arange(10.0, 15.0)[:, None])
    assert thinned.stride == 1
    np.testing.assert_array_equal(thinned.rows[:, 0], np.arange(15.0))
