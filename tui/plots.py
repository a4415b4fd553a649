"""The lab's plots drawn in characters, for the app at 80x24 and for `fit --plot` over SSH: the
2D ellipse and its correction onto the circle, the angle about each axis against time (a
rest's bias-removed drift, a turn's angle), and a rest's Allan deviation. Marks are letters
and symbols: a plot reads without colour, in a log, and redraws cheaply over SSH."""

import numpy as np
from numpy.typing import NDArray
from rich.text import Text

from tumblecal.algorithms.result import Calibration

PLOT_ROWS = 8  # of the plot itself: with its title and time axis, ten lines of a terminal
LABEL_WIDTH = 10  # "-0.00193 │": three significant digits, a sign and the frame


def plot_cells(
    t_s: NDArray[np.float64],
    angle_deg: NDArray[np.float64],
    width: int,
    height: int,
    axes: str = "xyz",
    zero: bool = True,
) -> tuple[list[list[str]], float, float]:
    """The plot's grid (`height` rows of `width` cells: an axis letter, `*`, `·` on the zero
    line, or a space) and the angles its top and bottom rows stand for.

    t_s : (n,) times, increasing; angle_deg : (n, d), about `axes`. Each column shows the last
    sample of its stretch of time, so a long rest costs `width` points to draw; the range is
    that of the points shown, and holds zero, drawn, unless `zero` is false (a log scale's).
    """
    span_s = float(t_s[-1] - t_s[0])
    column = np.zeros(len(t_s), dtype=int)
    if span_s > 0:
        column = np.floor((t_s - t_s[0]) / span_s * (width - 1) + 0.5).astype(int)
    last = np.flatnonzero(np.r_[column[1:] != column[:-1], True])  # each column's last sample
    shown = angle_deg[last]
    top, bottom = float(shown.max()), float(shown.min())
    if zero:
        top, bottom = max(0.0, top), min(0.0, bottom)
    if top - bottom < 1e-9:  # a flat trace: a range around it, not a division by zero
        top, bottom = top + 1e-3, bottom - 1e-3
    rows = np.rint((top - shown) / (top - bottom) * (height - 1)).astype(int)
    cells = [[" "] * width for _ in range(height)]
    if zero:
        cells[round(top / (top - bottom) * (height - 1))] = ["·"] * width
    for axis, name in enumerate(axes[: angle_deg.shape[1]]):
        for row, at in zip(rows[:, axis], column[last], strict=True):
            cells[row][at] = "*" if cells[row][at] in ("x", "y", "z", "*") else name
    return cells, top, bottom


def angle_plot(
    title: str,
    t_s: NDArray[np.float64],
    angle_deg: NDArray[np.float64],
    width: int,
    height: int,
    axes: str = "xyz",
) -> Text:
    """`title`, then the angle's plot in `width` characters (labels included) by `height` rows,
    then its time axis."""
    text = Text(title)
    plot_width = width - LABEL_WIDTH
    if len(t_s) < 2 or plot_width < 5 or height < 2:
        return text
    cells, top, bottom = plot_cells(t_s, angle_deg, plot_width, height, axes)
    for number, row in enumerate(cells):
        label = {0: f"{top:+.3g}", height - 1: f"{bottom:+.3g}"}.get(number, "")
        text.append(f"\n{label:>{LABEL_WIDTH - 2}} │", style="grey50")
        # one span a row: styled cell by cell, a live plot took 45 ms a redraw (and as many
        # escape codes over SSH); the letters tell the axes apart
        text.append("".join(row))
    span = f"{t_s[-1] - t_s[0]:.1f} s"
    text.append(
        f"\n{' ' * LABEL_WIDTH}0 s{span:>{max(plot_width - 3, len(span) + 1)}}", style="grey50"
    )
    return text


def allan_plot(
    tau_s: NDArray[np.float64],
    adev_dps: NDArray[np.float64],
    read_to_tau_s: float,
    width: int,
    height: int,
    axes: str = "xyz",
) -> Text:
    """The Allan deviation (k, d) against tau (k,), both on log scales, in `width` characters
    by `height` rows: past the `¦` column, taus the rest holds too few times to read."""
    text = Text("Allan deviation (dps) against tau, log-log; past ¦, too few clusters to read")
    plot_width = width - LABEL_WIDTH
    shown = np.all(adev_dps > 0, axis=1)
    if shown.sum() < 2 or plot_width < 5 or height < 2:
        return text
    tau, sigma = np.log10(tau_s[shown]), np.log10(adev_dps[shown])
    cells, top, bottom = plot_cells(tau, sigma, plot_width, height, axes, zero=False)
    limit = round(
        (np.log10(read_to_tau_s) - tau[0]) / max(tau[-1] - tau[0], 1e-12) * (plot_width - 1)
    )
    if limit < plot_width - 1:
        for row in cells:
            row[limit + 1] = "¦" if row[limit + 1] == " " else row[limit + 1]
    for number, row in enumerate(cells):
        label = {0: f"{10**top:.3g}", height - 1: f"{10**bottom:.3g}"}.get(number, "")
        text.append(f"\n{label:>{LABEL_WIDTH - 2}} │", style="grey50")
        text.append("".join(row))
    first, last = f"{tau_s[shown][0]:.3g} s", f"{tau_s[shown][-1]:.3g} s"
    text.append(
        f"\n{' ' * LABEL_WIDTH}{first}{last:>{max(plot_width - len(first), len(last) + 1)}}",
        style="grey50",
    )
    return text


def rest_allan_plot(calibration: Calibration, width: int) -> Text | None:
    """A fitted rest's Allan deviation, as its fit read it; None for a fit without one."""
    allan = calibration.details.get("allan") or {}
    if not allan:
        return None
    return allan_plot(
        np.asarray(allan["tau_s"], dtype=float),
        np.asarray(allan["adev_dps"], dtype=float),
        allan["read_to_tau_s"],
        width,
        PLOT_ROWS,
        "".join(axis[-1] for axis in calibration.details.get("axes", ["x", "y", "z"])),
    )


def circle_plot(
    raw: NDArray[np.float64], corrected: NDArray[np.float64], radius: float = 1.0, rows: int = 10
) -> Text:
    """2D points (n, 2) before (`o`) and after (`•`) their correction, with the circle of
    `radius` they should land on (`·`), on a grid of `rows` by 2 rows + 1 columns (a character
    is about twice as tall as wide: a circle looks round)."""
    columns = 2 * rows + 1
    turn = np.linspace(0, 2 * np.pi, 120)
    circle = radius * np.column_stack([np.cos(turn), np.sin(turn)])
    span = float(np.max(np.abs(np.vstack([raw, corrected, circle])))) * 1.05
    grid = [[(" ", "")] * columns for _ in range(rows)]
    for points, mark, style in (
        (circle, "·", "grey50"),
        (raw, "o", "yellow"),
        (corrected, "•", "green"),
    ):
        across = np.round((points[:, 0] / span + 1) / 2 * (columns - 1)).astype(int)
        down = np.round((1 - points[:, 1] / span) / 2 * (rows - 1)).astype(int)
        for row, column in zip(down, across, strict=True):
            grid[row][column] = (mark, style)
    circle_name = "unit circle" if radius == 1 else f"circle of radius {radius:g}"
    text = Text(f"o raw  • corrected  · {circle_name}\n", style="bold")
    for number, row in enumerate(grid):
        for mark, style in row:
            text.append(mark, style=style)
        if number < rows - 1:
            text.append("\n")
    return text
