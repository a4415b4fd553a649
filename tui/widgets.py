"""Live widgets that fit an 80x24 terminal: a coverage map of directions, and the latest reading."""

import numpy as np
from numpy.typing import NDArray
from rich.text import Text
from textual.widget import Widget

from tumblecal.algorithms.coverage import coverage_summary, unit_directions

MAP_ROWS, MAP_COLUMNS = 5, 24  # latitude bands x longitude sectors
SHADES = ((3, "█", "green"), (1, "▒", "yellow"), (0, "·", "grey50"))
MAX_KEPT = 20_000  # samples behind the map: a few ms a redraw at any capture length


class CoverageMap(Widget):
    """Where a sensor's field has pointed: a latitude-longitude grid of the directions seen
    (about the running mid-range centre, as a tumble fills in), with the 80-section share and
    MotionCal's gap error, so a user sees which way to turn next."""

    DEFAULT_CSS = "CoverageMap { width: 28; height: 7; }"

    def __init__(self, sensor: str, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self.sensor = sensor
        self.counts = np.zeros((MAP_ROWS, MAP_COLUMNS), dtype=np.int64)
        self._low = np.full(3, np.inf)
        self._high = np.full(3, -np.inf)
        self._samples: list[NDArray[np.float64]] = []
        self.summary: dict[str, float] = {}

    def add(self, samples: NDArray[np.float64]) -> None:
        """New samples (n, 3), counts."""
        if not len(samples):
            return
        self._low = np.minimum(self._low, samples.min(axis=0))
        self._high = np.maximum(self._high, samples.max(axis=0))
        self._samples.append(samples)
        everything = np.vstack(self._samples)
        if len(everything) > MAX_KEPT:  # a live picture: halve the history, not the redraw rate
            everything = everything[::2]
        self._samples = [everything]
        centre = (self._low + self._high) / 2
        if np.any(self._high - self._low <= 0):
            return
        directions = unit_directions(everything - centre)
        latitude = np.arcsin(np.clip(directions[:, 2], -1, 1))
        longitude = np.arctan2(directions[:, 1], directions[:, 0])
        # equal-area bands: sin(latitude) spaced evenly
        rows = np.clip(((np.sin(latitude) + 1) / 2 * MAP_ROWS).astype(int), 0, MAP_ROWS - 1)
        columns = ((longitude + np.pi) / (2 * np.pi) * MAP_COLUMNS).astype(int) % MAP_COLUMNS
        self.counts = np.zeros((MAP_ROWS, MAP_COLUMNS), dtype=np.int64)
        np.add.at(self.counts, (MAP_ROWS - 1 - rows, columns), 1)
        self.summary = coverage_summary(directions)
        self.refresh()

    def render(self) -> Text:
        text = Text(f"{self.sensor} coverage\n", style="bold")
        for row in self.counts:
            for count in row:
                mark, style = next((m, s) for least, m, s in SHADES if count >= least)
                text.append(mark, style=style)
            text.append("\n")
        if self.summary:
            text.append(
                f"{100 * self.summary['sections_share']:.0f}% of 80, "
                f"gaps {self.summary['gap_error_pct']:.0f}%"
            )
        else:
            text.append("waiting for samples")
        return text


class Readout(Widget):
    """The newest sample in units a person reads: g, uT, dps, and the field magnitudes."""

    DEFAULT_CSS = "Readout { height: 4; }"

    def __init__(self, columns: tuple[str, ...], counts_per_unit: dict[str, float]) -> None:
        super().__init__()
        self.columns = columns
        self.counts_per_unit = counts_per_unit
        self.row: NDArray[np.float64] | None = None
        self.samples = 0
        self.elapsed_s = 0.0

    def show(self, rows: NDArray[np.float64], samples: int) -> None:
        self.row = rows[-1]
        self.samples = samples
        if self.columns and self.columns[0] == "t_s":
            self.elapsed_s = float(rows[-1, 0])
        self.refresh()

    def render(self) -> Text:
        text = Text(f"{self.samples} samples, {self.elapsed_s:.1f} s")
        if self.row is None:
            return text
        for sensor, unit in (("accel", "g"), ("mag", "uT"), ("gyro", "dps")):
            names = [f"{sensor[0]}{axis}" for axis in "xyz"]
            if not all(name in self.columns for name in names):
                continue
            values = np.array([self.row[self.columns.index(n)] for n in names])
            values = values / self.counts_per_unit.get(sensor, 1.0)
            text.append(
                f"\n{sensor:<6}"
                + "".join(f"{v:>9.3f}" for v in values)
                + f"   |{sensor[0]}| {np.linalg.norm(values):7.3f} {unit}"
            )
        return text
