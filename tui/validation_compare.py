"""Another tool's calibration held to a session's validation samples beside the session's:
what `profile --compare` shows of a vehicle's or a MotionCal board's own calibration."""

import functools
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.metrics import norm_spread_pct
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.steps import SENSOR_COLUMNS, UNITS


def print_validation(
    session: Session,
    calibration: Mapping[str, Any],
    theirs: Mapping[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
    who: str,
) -> None:
    """Each field sensor's validation samples of the session, corrected by another's
    calibration (`theirs`, `A @ raw + b` of the session's counts, held by `who`) and by the
    session's: how far each leaves them from a sphere, each at its own size."""
    shown = [s for s in ("mag", "accel") if s in theirs and s in calibration["sensors"]]
    # both sensors come of one tumble step and revision: its table and raw file read once
    validated = functools.cache(
        lambda revision, step: session.residual_rows(revision, step, "validation")
    )
    raw_of = functools.cache(session.read_raw)
    if shown:
        print("  the session's validation samples, norm RMS % about each one's mean field:")
    for sensor in shown:
        fit = calibration["sensors"][sensor]
        source = fit.get("source", {})
        step, revision = source.get("step"), source.get("revision")
        if step is None or revision is None:
            continue
        rows = validated(revision, step).get(sensor, np.zeros(0, dtype=np.intp))
        if not len(rows):
            print(f"    {sensor:<6}no validation samples: the session was fitted with --holdout 0")
            continue
        raw = raw_of(step).get(*SENSOR_COLUMNS[sensor])[rows]
        cells = []
        for A, b in (theirs[sensor], (np.array(fit["A"]), np.array(fit["b"]))):
            spread, size = norm_spread_pct(raw @ A.T + b)
            cells.append(f"{spread:6.3f} ({size:.2f} {UNITS[sensor]})")
        print(f"    {sensor:<6}{who:<8}{cells[0]}   session {cells[1]}   {len(rows)} samples")
