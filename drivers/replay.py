"""A recorded session step as a `Source`: play a capture again, at its pace or faster."""

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.session.directory import Session
from tumblecal.drivers.source import SourceError


class ReplayedStep:
    """The rows of one step of a session, released as their `t_s` falls due (scaled by `speed`);
    `speed=None` hands them all out at once."""

    def __init__(
        self,
        session_path: Path,
        step: str,
        speed: float | None = 1.0,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        session = Session.open(Path(session_path))
        if step not in session.steps:
            recorded = ", ".join(session.steps) or "none"
            raise SourceError(f"{session.id} has no {step} step to replay (it has: {recorded})")
        table = session.read_raw(step)
        self.columns = table.columns
        self._data = table.data
        self.rate_hz = float(session.steps[step].get("rate_hz") or 100.0)
        self._device = {**session.device, "replayed_from": f"{session.id}/{step}"}
        if "t_s" in table.columns:
            times = table.get("t_s")[:, 0]
        else:
            times = np.arange(len(table.data)) / self.rate_hz
        self._due_s = times - (times[0] if len(times) else 0.0)
        self._speed = speed
        self._clock = clock
        self._sleep = sleep
        self._t0 = clock()
        self._next = 0

    @property
    def pace(self) -> float:
        """Seconds of the recording played a second (all at once: in the first read)."""
        return 1.0 if self._speed is None else self._speed

    @property
    def finished(self) -> bool:
        return self._next >= len(self._data)

    def device(self) -> dict[str, Any]:
        return dict(self._device)

    def go_on_after(self, samples: int) -> None:
        """Play on from the row after the `samples` a resumed capture kept, so none is
        recorded twice; past the last row, it is finished."""
        self._next = min(samples, len(self._data))
        if self._speed is not None and not self.finished:
            self._t0 = self._clock() - self._due_s[self._next] / self._speed

    def read(self, timeout_s: float) -> NDArray[np.float64]:
        if self._speed is None:
            end = len(self._data)
        else:
            if not self.finished:
                self._sleep(timeout_s)
            elapsed = (self._clock() - self._t0) * self._speed
            end = int(np.searchsorted(self._due_s, elapsed, side="right"))
        rows = self._data[self._next : end]
        self._next = max(end, self._next)
        return rows

    def close(self) -> None:
        """Nothing to release: the rows were read when it opened."""
