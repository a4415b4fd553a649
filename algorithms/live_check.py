"""A session's calibration applied to a capture as it arrives: the corrected magnitude of the
newest sample and the norm error so far, against the field the fit was made for. A second
tumble recorded after a fit is then checked while the sensor turns, as MotionCal shows its
calibrated sphere, and not only once it is fitted."""

from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.steps import MISMATCH_RATIO, SENSOR_COLUMNS
from tumblecal.algorithms.stillness import (
    StillnessOptions,
    rate_from_times,
    rest_floor,
    window_std,
)

CHECKED = ("accel", "mag")  # the sensors whose corrected magnitude is a known field
DEFAULT_RATE_HZ = 100.0  # where rows carry no time
MAX_SPREADS = 20_000  # the windows behind the noise floor: a few minutes at 100 samples/s
MAX_BLOCK = 50_000  # rows taken at once: a long log costs the memory of a short one


@dataclass
class FieldMap:
    """One sensor's `corrected = A @ raw + b`, raw in the capture's counts, and its field F."""

    A: NDArray[np.float64]
    b: NDArray[np.float64]
    magnitude: float
    unit: str
    squares: float = 0.0  # sum of (|corrected| / F - 1)^2 over the samples so far
    ratios: float = 0.0  # sum of |corrected| / F over them
    samples: int = 0
    newest: float | None = None  # |corrected| of the newest sample
    # the accelerometer reads gravity only at rest: its error counts the samples whose centred
    # window spreads as little as the fit's stillness detector lets a hold's
    still_only: bool = False
    window: int | None = None  # samples, set by the first block's rate
    min_run: int | None = None  # the detector's shortest hold, samples
    recent: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    spreads: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))  # for the floor
    steps: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))  # and these
    run: int = 0  # judged still samples in a row up to the newest judged one
    pending: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))  # their norms,
    # while the run is shorter than a hold: counted once it is one, dropped if it ends first

    def add(self, raw: NDArray[np.float64], rate_hz: float) -> None:
        corrected = raw @ self.A.T + self.b
        norms = np.linalg.norm(corrected, axis=1)
        self.newest = float(norms[-1])
        if self.still_only:
            # each sample is judged once the window centred on it is complete, as the fit's
            # detector judges it: half a window after it arrives
            if self.window is None:
                options = StillnessOptions()
                self.window = max(3, round(options.window_s * rate_hz))
                self.min_run = max(1, round(options.min_hold_s * rate_hz))
            window = self.window
            rows = np.vstack([self.recent, corrected])
            self.recent = rows[-(window - 1) :]
            self.steps = np.vstack([self.steps, np.abs(np.diff(rows[-len(raw) - 1 :], axis=0))])
            self.steps = self.steps[-MAX_SPREADS:]
            if len(rows) < window:
                return
            # the detector's own spread, of the windows the rows so far complete
            spread = window_std(rows, window)[window // 2 :][: len(rows) - window + 1]
            spreads = np.concatenate([self.spreads, spread])
            self.spreads = spreads[-MAX_SPREADS:]
            centres = np.linalg.norm(rows[window // 2 :][: len(spread)], axis=1)
            norms = self.held(centres, spread <= self.still_threshold(spreads))
        self.squares += float(np.sum((norms / self.magnitude - 1) ** 2))
        self.ratios += float(np.sum(norms / self.magnitude))
        self.samples += len(norms)

    def held(self, norms: NDArray[np.float64], still: NDArray[np.bool_]) -> NDArray[np.float64]:
        """The norms (n,) of the judged samples in runs of still ones as long as the detector's
        shortest hold (0.2 s), a run going on from the block before: a moment's pause in a
        turn is no hold, for the fit or here."""
        min_run = self.min_run or 1
        counted = []
        going_on: tuple[int, NDArray[np.float64]] | None = None  # a run reaching the block's end
        edges = np.flatnonzero(np.diff(np.concatenate([[0], still.astype(np.int8), [0]])))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            part = norms[start:stop]
            run = len(part)
            if start == 0:  # the run the block before ended with goes on
                run += self.run
                if self.run < min_run:
                    part = np.concatenate([self.pending, part])
            if run >= min_run:
                counted.append(part)
            if stop == len(still):
                going_on = run, part
        self.run, self.pending = 0, norms[:0]
        if going_on is not None:
            self.run = going_on[0]
            self.pending = going_on[1] if self.run < min_run else norms[:0]
        return np.concatenate(counted) if counted else norms[:0]

    def still_threshold(self, spreads: NDArray[np.float64]) -> float:
        """The fit's detector's threshold on a window's spread, from the spreads and the
        neighbouring samples' steps so far."""
        options = StillnessOptions()
        floor = options.floor_factor * rest_floor(spreads, self.steps)
        return min(
            max(floor, options.absolute_threshold * self.magnitude),
            options.ceiling_threshold * self.magnitude,
        )


@dataclass
class LiveCheck:
    revision: str
    maps: dict[str, FieldMap] = field(default_factory=dict)
    device: Mapping[str, Any] = field(default_factory=dict)  # the sensor it was made for

    @classmethod
    def of(
        cls, calibration: Mapping[str, Any], sensors: Collection[str] = CHECKED
    ) -> "LiveCheck | None":
        """The check a calibration file gives of `sensors` (those a step records), or None if
        it calibrates no field sensor of them."""
        maps = {
            name: FieldMap(
                np.array(sensor["A"], dtype=float),
                np.array(sensor["b"], dtype=float),
                float(sensor["reference_magnitude"]),
                sensor["unit"],
                still_only=name == "accel",
            )
            for name, sensor in calibration.get("sensors", {}).items()
            if name in CHECKED and name in sensors and sensor.get("reference_magnitude")
        }
        device = calibration.get("device", {})
        return cls(str(calibration["revision"]), maps, device) if maps else None

    def add(self, rows: NDArray[np.float64], columns: tuple[str, ...]) -> None:
        """Rows (n, k) of raw counts under `columns`, as the capture wrote them."""
        times = rows[:, columns.index("t_s")] if "t_s" in columns else None
        rate = rate_from_times(times, DEFAULT_RATE_HZ)
        for name, fit in self.maps.items():
            if not all(column in columns for column in SENSOR_COLUMNS[name]) or not len(rows):
                continue
            raw = rows[:, [columns.index(column) for column in SENSOR_COLUMNS[name]]]
            for start in range(0, len(raw), MAX_BLOCK):  # an hour's log as a capture's blocks
                fit.add(raw[start : start + MAX_BLOCK], rate)

    def mismatches(self) -> list[str]:
        """What to say of each sensor whose corrected magnitudes average more than
        MISMATCH_RATIO off its field: the log is not in the units the calibration was made
        for, or not of its sensor, and no calibration error reads like that."""
        said = []
        for name, fit in self.maps.items():
            mean = fit.ratios / fit.samples if fit.samples else 1.0
            if not 1 / MISMATCH_RATIO <= mean <= MISMATCH_RATIO:
                said.append(
                    f"{name}: the corrected magnitudes average {mean:.2f} times the "
                    f"{fit.magnitude:g} {fit.unit} the calibration was made for: this log is "
                    "in other units (counts per unit) or from another sensor than the "
                    "calibration's; check --columns, and calibrate this sensor as it logs"
                )
        return said

    def rms_pct(self, sensor: str) -> float | None:
        fit = self.maps[sensor]
        return 100 * np.sqrt(fit.squares / fit.samples) if fit.samples else None

    def text(self) -> str:
        seen = {
            name: (fit, fit.newest) for name, fit in self.maps.items() if fit.newest is not None
        }
        if not seen:
            return f"calibration {self.revision} will be applied to these samples as they come"
        newest = ", ".join(
            f"|{name[0]}| {norm:.3f} {fit.unit} ({100 * (norm / fit.magnitude - 1):+.2f}%)"
            for name, (fit, norm) in seen.items()
        )
        return (
            f"calibration {self.revision} applied: {newest}\nnorm error RMS so far: {self.errors()}"
        )

    def errors(self) -> str:
        """Each sensor's norm error over the samples it counted, as `mag 1.06% of 975`."""
        return ", ".join(
            f"{name} {rms:.2f}% of {fit.samples}{' still' if fit.still_only else ''}"
            if (rms := self.rms_pct(name)) is not None
            else f"{name}: no {'still ' if fit.still_only else ''}sample"
            for name, fit in self.maps.items()
            if fit.newest is not None
        )
