"""Live widgets that fit an 80x24 terminal: coverage of directions, the newest reading, and
what a step still needs."""

import time

import numpy as np
from numpy.typing import NDArray
from rich.text import Text
from textual.widget import Widget
from textual.widgets import Static

from tumblecal.algorithms.coverage import RunningCoverage
from tumblecal.algorithms.gyro import RateIntegral
from tumblecal.algorithms.live_quality import HoldsCount, LiveQuality, live_holds, live_quality
from tumblecal.algorithms.sketch_events import calib_stat_said
from tumblecal.algorithms.steps import SENSOR_COLUMNS, UNITS
from tumblecal.algorithms.stillness import rate_from_times
from tumblecal.algorithms.thinned import ThinnedRows
from tumblecal.tui.plots import PLOT_ROWS, angle_plot, circle_plot
from tumblecal.tui.step_quality import (
    PLOT_TITLES,
    gyro_text,
    judged_angle,
    sensor_of,
    shown_for,
    sides_text,
)

MAP_ROWS, MAP_COLUMNS = 5, 24  # latitude bands x longitude sectors
SHADES = ((3, "█", "green"), (1, "▒", "yellow"), (0, "·", "grey50"))
FIT_EVERY_S = 1.0  # the live fit is redone once a second, not on every block
# accelerometer rows behind the live count of holds: 10 min at 100 Hz before the stride
# doubles (a hold is found in 0.25 s windows, which the 20,000 a map keeps would thin out)
HOLDS_KEPT = 60_000


class CoverageMap(Widget):
    """Where a sensor's field has pointed: a latitude-longitude grid of the directions seen
    (about the centre of a running sphere fit, as a tumble fills in), with the 80-section share,
    MotionCal's gap error and, for the magnetometer, a live fit error and drift, so a user sees
    which way to turn next, how well the samples so far lie on one ellipsoid, and whether the
    field changed as they went (iron moved nearby: start again). For the accelerometer it
    counts the distinct places the sensor was held still, which its default fit rests on."""

    DEFAULT_CSS = "CoverageMap { width: 34; height: 8; }"

    def __init__(self, sensor: str, holds: HoldsCount | None = None, **kwargs: object) -> None:
        """`holds`: count the places an accelerometer was held still (in a tumble) so."""
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self.sensor = sensor
        self.counted = holds
        self.coverage = RunningCoverage(grid=(MAP_ROWS, MAP_COLUMNS))
        self.quality: LiveQuality | None = None
        self.holds: int | None = None
        self._accel = ThinnedRows(3, HOLDS_KEPT) if holds is not None else None
        self._rate_hz = 100.0  # until timestamps say otherwise
        self._fitted_at = -np.inf
        self._unfitted = False  # samples arrived since the live fit was last redone
        self.unmapped: str | None = None  # why the step's rows point nowhere, where they don't

    @property
    def summary(self) -> dict[str, float | int]:
        return self.coverage.summary

    @property
    def counts(self) -> NDArray[np.intp]:
        """Samples per cell of the map (MAP_ROWS, MAP_COLUMNS), the north on top."""
        return self.coverage.grid_counts.reshape(MAP_ROWS, MAP_COLUMNS)

    def add(self, samples: NDArray[np.float64], t_s: NDArray[np.float64] | None = None) -> None:
        """New samples (n, 3), counts, and their times (n,) where the rows carry them."""
        if not len(samples):
            return
        self.coverage.add(samples)  # counted once a fit fixes the centre; shown either way
        self._rate_hz = rate_from_times(t_s, self._rate_hz)
        if self._accel is not None:
            self._accel.add(samples)
        self._unfitted = True
        if time.monotonic() - self._fitted_at >= FIT_EVERY_S:
            self.catch_up()
        self.refresh()

    def catch_up(self) -> None:
        """Redo the live fit on every sample added, as a stopped capture's figures must be:
        between the once-a-second fits the last second's holds went uncounted (a tumble
        stopped showing 16 of 18 places held that its 18 then fitted on)."""
        if not self._unfitted:
            return
        self._fitted_at, self._unfitted = time.monotonic(), False
        # a magnetometer's fit error: an accelerometer's norm moves with every push of the
        # hand, and its holds count instead
        if self.sensor == "mag":
            self.quality = live_quality(self.coverage.samples)
        elif self._accel is not None and self.counted is not None and self.summary:
            rate_hz = self._rate_hz / self._accel.stride
            self.holds = live_holds(self._accel.rows, rate_hz, self.counted.options)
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
            quality = self.quality
            if quality is not None:
                text.append(f", fit {quality.fit_error_pct:.1f}%")
                if quality.drifting:
                    text.append(
                        f"\nfield changed {quality.drift_pct:+.0f}%, start again", style="bold red"
                    )
                elif quality.offset_moving:
                    text.append(
                        f"\noffset moved {quality.offset_shift_pct:.0f}%, start again",
                        style="bold red",
                    )
                elif quality.drift_pct is not None:
                    text.append(f"\ndrift {quality.drift_pct:+.1f}%, 2nd half vs 1st")
            target = None if self.counted is None else self.counted.target
            if self.holds is not None:
                if target is None:  # a validation tumble's: no number is enough
                    text.append(f"\nheld still in {self.holds} places")
                elif self.holds >= target:
                    text.append(f"\nheld still in {self.holds} places, enough", style="green")
                else:
                    text.append(f"\nheld still in {self.holds} of {target} places", style="yellow")
        elif len(self.coverage.samples):
            text.append("no centre fixed yet: keep turning")
        else:
            text.append(self.unmapped or "waiting for samples")
        return text


def update_text(widget: Static, text: str) -> None:
    """Show `text` in `widget`, laying the screen out again only when its shape changes: a
    layout for every block of rows was most of the app's CPU while recording."""
    old = str(widget.content)
    if text != old:
        same_shape = len(text) == len(old) and text.count("\n") == old.count("\n")
        widget.update(text, layout=not same_shape)


def elapsed_s(t_s: NDArray[np.float64], before: float | None = None) -> float:
    """The time rows at `t_s` span, going on from a row at `before`: an imported log's clock
    need not start at 0, and the course's files, one after another, start theirs again."""
    steps = np.diff(t_s if before is None else np.concatenate([[before], t_s]))
    return float(steps[steps > 0].sum())


class Readout(Widget):
    """The newest sample in units a person reads: g, uT, dps, and the field magnitudes."""

    DEFAULT_CSS = "Readout { height: auto; max-height: 4; }"

    def __init__(self, columns: tuple[str, ...], counts_per_unit: dict[str, float]) -> None:
        super().__init__()
        self.columns = columns
        self.counts_per_unit = counts_per_unit
        self.row: NDArray[np.float64] | None = None
        self.samples = 0
        self.elapsed_s = 0.0  # the time the rows span, from their first
        self._last_t: float | None = None
        self._shown: tuple[str, ...] | None = None  # the sensors of the lines laid out
        # the chip calibrates itself in its fusion modes (an Adafruit example's NDOF), and its
        # CALIB_STAT then says how far; in the AMG mode the BNO055 driver sets, it does not
        self.fusion = False

    def sensors(self) -> tuple[str, ...]:
        """The sensors whose three columns the rows carry: a line each under the count."""
        return tuple(s for s in UNITS if all(name in self.columns for name in SENSOR_COLUMNS[s]))

    def show(self, rows: NDArray[np.float64], samples: int) -> None:
        self.row = rows[-1]
        self.samples = samples
        if self.columns and self.columns[0] == "t_s":
            self.elapsed_s += elapsed_s(rows[:, 0], self._last_t)
            self._last_t = float(rows[-1, 0])
        # its height follows the sensors the rows carry; laid out again only when that changes
        shown = self.sensors()
        self.refresh(layout=shown != self._shown)
        self._shown = shown

    def render(self) -> Text:
        timed = bool(self.columns) and self.columns[0] == "t_s"
        text = Text(f"{self.samples} samples" + (f", {self.elapsed_s:.1f} s" if timed else ""))
        if self.row is None:
            return text
        if "temp" in self.columns:  # the chip's own: a gyroscope's bias follows it
            text.append(f", chip at {self.row[self.columns.index('temp')]:g} degC")
        if self.fusion and "calib_stat" in self.columns:
            status = calib_stat_said(self.row[self.columns.index("calib_stat")])
            text.append(f", its own calibration {status}")
        for sensor in self.sensors():
            values = np.array([self.row[self.columns.index(n)] for n in SENSOR_COLUMNS[sensor]])
            values = values / self.counts_per_unit.get(sensor, 1.0)
            text.append(
                f"\n{sensor:<6}"
                + "".join(f"{v:>9.3f}" for v in values)
                + f"   |{sensor[0]}| {np.linalg.norm(values):7.3f} {UNITS[sensor]}"
            )
        return text


class StepQuality(Widget):
    """What this step still needs, from the samples so far (see `step_quality`); under it, for
    a rest's drift and a turn, the angle about each axis against time."""

    DEFAULT_CSS = """
    StepQuality { height: 2; }
    StepQuality.plotted { height: 12; }  /* two lines of text, the plot title, 8 rows, time */
    """
    shown_for = staticmethod(shown_for)

    def __init__(self, step: str, counts_per_unit: dict[str, float], rate_hz: float = 100.0):
        super().__init__()
        self.step = step
        self.counts_per_unit = counts_per_unit.get(sensor_of(step), 1.0)
        self.rate_hz = rate_hz
        self._rows = ThinnedRows(4)  # t_s, then the sensor's three axes
        self._rates = RateIntegral()  # a gyroscope's, over every sample
        self.label = ""
        self.text = ""

    def recorded_in(self, counts_per_unit: dict[str, float], rate_hz: float | None) -> None:
        """Read recorded samples in their step's own units and rate (an imported log's)."""
        self.counts_per_unit = counts_per_unit.get(sensor_of(self.step), self.counts_per_unit)
        self.rate_hz = rate_hz or self.rate_hz

    def add(self, values: NDArray[np.float64], t_s: NDArray[np.float64] | None) -> None:
        """New samples (n, 3) of the step's sensor, counts, and their times."""
        if not len(values):
            return
        if t_s is None:  # untimed: spaced at the rate, on from the samples before
            t_s = (self._rows.seen + np.arange(len(values))) / self.rate_hz
        self._rows.add(np.column_stack([t_s, values]))
        counts = self._rows.rows[:, 1:]
        if self.step == "six-position":
            self.text = sides_text(counts, self.rate_hz / self._rows.stride)  # as thinned
        else:
            self._rates.add(t_s, values / self.counts_per_unit)
            self.text = gyro_text(self.step, self._rates, counts, self.label, " so far")
        if self.step in PLOT_TITLES and self._rates.count > 1:  # room for the plot, from its line
            self.add_class("plotted")
        self.refresh()

    def reset(self, label: str = "") -> None:
        """Start afresh, as a new turn begins."""
        self._rows = ThinnedRows(4)
        self._rates = RateIntegral()  # the plot keeps its room: the screen does not jump
        self.label = label
        self.text = f"{label}turned so far (deg): waiting for samples"
        self.refresh()

    def render(self) -> Text:
        if not self.has_class("plotted"):
            return Text(self.text)
        times, angle = judged_angle(self.step, self._rates)
        plot = angle_plot(PLOT_TITLES[self.step], times, angle, self.content_size.width, PLOT_ROWS)
        # the plot begins on the third line, under a turn's one line of text or a rest's two
        return Text(self.text.ljust(len(self.text) + 2 - self.text.count("\n"), "\n")) + plot


class ScatterPlot(Widget):
    """2D points on a character grid: the raw ellipse, and after a fit the corrected circle,
    with the unit circle they should land on."""

    # as tall as 80x24 leaves beside the step's text, status and a three-line result
    DEFAULT_CSS = "ScatterPlot { width: auto; height: 13; padding: 0 1; }"

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self.raw = np.empty((0, 2))
        self.corrected = np.empty((0, 2))

    def add(self, points: NDArray[np.float64]) -> None:
        self.raw = np.vstack([self.raw, points])
        self.refresh()

    def show_corrected(self, points: NDArray[np.float64]) -> None:
        self.corrected = points
        self.refresh()

    def render(self) -> Text:  # the legend's line, then a grid row per line of height
        return circle_plot(self.raw, self.corrected, rows=max(self.content_size.height - 1, 5))
