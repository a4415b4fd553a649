"""A simulated BNO055 as a `Source`: a lab step of the session simulator, played in real time.

It needs no port, so `make run`, demos and tests capture from it; its counts are the chip's
(1 mg, 1/16 uT, 1/16 dps), so whatever it records fits like a real sensor's.
"""

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.simulate import simulate_session
from tumblecal.drivers.source import SourceError

# steps where more of the same rows is only more of the same orientations: these loop. A rest
# or a turn is played once: looped, a rest would repeat its noise (its Allan deviation and drift
# would be of the loop) and the turns would add up past their known angles
LOOPED_STEPS = ("six-position", "minmax", "tumble", "tumble-validation")


class SimulatedBNO055:
    """Rows of one simulated step, paced at its rate (or as fast as asked with `speed`), looped
    (`loop`, by default for LOOPED_STEPS) or played once, as the 2D points, rests and turns are."""

    def __init__(
        self,
        seed: int = 0,
        step: str = "tumble",
        speed: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        loop: bool | None = None,
    ) -> None:
        steps, _, device = simulate_session(seed)
        if step not in steps:
            raise SourceError(f"the simulator has no step {step!r}: use one of {', '.join(steps)}")
        recording = steps[step]
        self.columns = recording.columns
        self._data = recording.data
        self.rate_hz = float(recording.rate_hz or 100.0)
        self._device = {**device, "step": step}
        self._speed = speed
        self._clock = clock
        self._sleep = sleep
        self._t0 = clock()
        self._served = 0
        self._loop = step in LOOPED_STEPS if loop is None else loop

    @property
    def pace(self) -> float:
        """Seconds of the recording played a second."""
        return self._speed

    @property
    def finished(self) -> bool:
        """Every row played, when not looping."""
        return not self._loop and self._served >= len(self._data)

    def device(self) -> dict[str, Any]:
        return dict(self._device)

    def go_on_after(self, samples: int) -> None:
        """Play on from the row after the `samples` a resumed capture kept, as the sensor would
        have gone on: to the sides and orientations it had not reached, or on through a rest
        (played again, its noise would repeat). The turns start again: a turn cut short cannot
        be finished, and more turns are what a resumed gyro-scale adds."""
        if "turn" in self.columns:
            return
        self._served = samples if self._loop else min(samples, len(self._data))
        self._t0 = self._clock() - self._served / (self.rate_hz * self._speed)

    def read(self, timeout_s: float) -> NDArray[np.float64]:
        self._sleep(timeout_s)
        due = int((self._clock() - self._t0) * self.rate_hz * self._speed)
        if not self._loop:
            due = min(due, len(self._data))
        index = np.arange(self._served, max(due, self._served))
        self._served = max(due, self._served)
        rows = self._data[index % len(self._data)].copy()
        if self.columns[0] == "t_s":  # time runs on through the loops
            rows[:, 0] = index / self.rate_hz
        return rows

    def close(self) -> None:
        """Nothing to release."""
