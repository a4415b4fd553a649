"""The lab's plots drawn by hand-computed cases: where each point and axis lands, and the labels."""

import numpy as np

from tumblecal.tui.plots import LABEL_WIDTH, allan_plot, angle_plot, circle_plot, plot_cells


def ramps() -> tuple[np.ndarray, np.ndarray]:
    """x climbs 0..4 deg over 4 s, y stays at 0, z falls 0..-4."""
    t_s = np.arange(5.0)
    return t_s, np.column_stack([t_s, np.zeros(5), -t_s])


def test_each_axis_lands_where_its_angle_is() -> None:
    cells, top, bottom = plot_cells(*ramps(), width=5, height=9)
    assert (top, bottom) == (4.0, -4.0)
    # one column a second, two degrees a row; zero is row 4, where all three start ("*")
    assert ["".join(row) for row in cells] == [
        "    x",
        "   x ",
        "  x  ",
        " x   ",
        "*yyyy",
        " z   ",
        "  z  ",
        "   z ",
        "    z",
    ]


def test_a_column_shows_its_last_sample_and_the_range_is_of_those_shown() -> None:
    t_s = np.arange(9.0)  # over 3 columns: t 0-1, 2-5 and 6-8 (the nearest column to each)
    angle = np.zeros((9, 3))
    angle[:, 0] = [0, 1, 2, 100, 4, 5, 6, 7, 8]  # the spike at 3 s is not a column's last
    cells, top, bottom = plot_cells(t_s, angle, width=3, height=9)
    assert (top, bottom) == (8.0, 0.0)
    columns = {c: r for r, row in enumerate(cells) for c, cell in enumerate(row) if cell == "x"}
    assert columns == {0: 7, 1: 3, 2: 0}  # 1, 5 and 8 deg, a degree a row down from 8


def test_a_still_trace_draws_its_zero_line_without_dividing_by_zero() -> None:
    cells, top, bottom = plot_cells(np.arange(4.0), np.zeros((4, 3)), width=4, height=3)
    assert top > 0 > bottom
    assert ["".join(row) for row in cells] == ["    ", "****", "    "]


def test_the_plot_is_labelled_with_its_range_and_its_time() -> None:
    lines = str(angle_plot("angle (deg)", *ramps(), width=LABEL_WIDTH + 5, height=9)).split("\n")
    assert lines[0] == "angle (deg)"
    assert lines[1] == f"{'+4':>{LABEL_WIDTH - 2}} │    x"
    assert lines[5] == f"{'':>{LABEL_WIDTH - 2}} │*yyyy"
    assert lines[9] == f"{'-4':>{LABEL_WIDTH - 2}} │    z"
    assert lines[10] == " " * LABEL_WIDTH + "0 s 4.0 s"  # past the plot's end: it is narrow


def test_too_narrow_or_too_short_a_record_gives_the_title_alone() -> None:
    assert str(angle_plot("angle", *ramps(), width=LABEL_WIDTH + 4, height=8)) == "angle"
    assert str(angle_plot("angle", *ramps(), width=80, height=1)) == "angle"
    t_s, angle = ramps()
    assert str(angle_plot("angle", t_s[:1], angle[:1], width=80, height=8)) == "angle"


def test_the_circle_plot_puts_each_point_where_it_is() -> None:
    """One raw point at (2, 0), corrected to (1, 0): a span of 2.1 (the largest, 5% more) over 5
    rows of 11 columns, so x = 2 lands in column 10, x = 1 in column 7 and x = -1 in column 3."""
    text = circle_plot(np.array([[2.0, 0.0]]), np.array([[1.0, 0.0]]), rows=5)
    title, *grid = text.plain.split("\n")
    assert title == "o raw  • corrected  · unit circle"
    assert [len(row) for row in grid] == [11] * 5
    assert grid[2][10] == "o"
    assert grid[2][7] == "•"  # on the circle: the corrected point is drawn over it
    assert grid[2][3] == "·"
    assert grid[2][5] == " "  # the centre is empty
    assert "circle of radius 2" in circle_plot(np.zeros((0, 2)), np.zeros((0, 2)), 2.0).plain


def test_the_allan_deviation_is_drawn_on_log_scales_with_the_taus_read_marked() -> None:
    # a decade of sigma a row over a decade of tau a column: x falls as 1 / tau, z as 10 / tau
    tau = 10.0 ** np.arange(5)
    adev = np.column_stack([1 / tau, np.full(5, 1e-4), 10 / tau])
    plot = allan_plot(tau, adev, read_to_tau_s=100.0, width=LABEL_WIDTH + 5, height=6, axes="xyz")
    lines = plot.plain.splitlines()
    assert lines[0].startswith("Allan deviation (dps) against tau, log-log; past ¦")
    assert [line[LABEL_WIDTH:] for line in lines[1:-1]] == [
        "z  ¦ ",
        "xz ¦ ",
        " xz¦ ",
        "  xz ",
        "   xz",
        "yyyy*",  # x meets y at 1e-4
    ]
    # the top and bottom rows are 10 and 1e-4 dps; the taus run 1 s to 10,000 s
    assert lines[1].startswith(f"{'10':>{LABEL_WIDTH - 2}} │")
    assert lines[6].startswith(f"{'0.0001':>{LABEL_WIDTH - 2}} │")
    assert lines[-1].split() == ["1", "s", "1e+04", "s"]
