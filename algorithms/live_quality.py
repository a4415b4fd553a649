"""What a user watches while a tumble is captured, before any fit: how well the samples so far
lie on one ellipsoid, whether the field changed as they went, and where the accelerometer was
held still."""

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.drift import drift_within, drifted, offset_moved
from tumblecal.algorithms.ellipsoid import (
    MODEL_PARAMETERS,
    REJECT_SIGMA,
    li_griffiths,
    robust_sigma,
)
from tumblecal.algorithms.errors import DegenerateDataError
from tumblecal.algorithms.split import split_samples
from tumblecal.algorithms.tumble import TumbleOptions
from tumblecal.algorithms.tumble_rows import SETTLED_HOLDS, find_holds

LIVE_FIT_SAMPLES = 5000  # a direct fit of this many takes a few ms: cheap enough to redo live


@dataclass(frozen=True)
class LiveQuality:
    """How well a tumble so far lies on one ellipsoid, and whether its field changed as it went."""

    fit_error_pct: float  # the norm RMS % a direct fit leaves: MotionCal's fit error
    drift_pct: float | None  # `drift.drift_within`'s change under that fit; None: too few pairs
    drifting: bool  # the change is one the fit would warn of
    offset_shift_pct: float | None = None  # the size of its offset's shift, where measured
    offset_moving: bool = False  # a shift the fit would warn of


@dataclass(frozen=True)
class HoldsCount:
    """How a tumble step's holds are counted live: over the rows its fit will use, toward the
    count that settles the full model where they train it, toward none where they check it."""

    every_row: bool  # the fit uses every row, not the default split's training part
    target: int | None  # SETTLED_HOLDS, or None for a validation tumble

    @property
    def options(self) -> TumbleOptions | None:
        return TumbleOptions(holdout=0) if self.every_row else None


def holds_count(step: str, validated_apart: bool) -> HoldsCount | None:
    """The count a `step` shows: a tumble trains on every row where a separate validation
    tumble is recorded (`validated_apart`), else on its split's training part; a validation
    tumble's still samples, all of them, check the fit. None for the other steps."""
    if step == "tumble":
        return HoldsCount(every_row=validated_apart, target=SETTLED_HOLDS)
    if step == "tumble-validation":
        return HoldsCount(every_row=True, target=None)
    return None


def live_holds(
    raw: NDArray[np.float64], rate_hz: float, options: TumbleOptions | None = None
) -> int | None:
    """The distinct sections a tumble so far (n, 3, in time order, at `rate_hz`) was held
    still in, within the part `options`' split trains on: the places the accelerometer's
    default fit would rest on were the capture stopped now (`split.stillness.orientations`).
    None while the samples fix no sphere."""
    options = options or TumbleOptions()
    if len(raw) < 2 * MODEL_PARAMETERS["ellipsoid"]:
        return None
    try:
        holds = find_holds(raw, None, rate_hz, options.seed)
    except DegenerateDataError:
        return None
    train = split_samples(len(raw), options.holdout, options.split_mode, options.seed).train
    return int(holds.held(train).sum())


def live_quality(raw: NDArray[np.float64]) -> LiveQuality | None:
    """The quality a user watches while turning the sensor, from a direct ellipsoid fit of the
    tumble so far (n, 3, in time order), over the samples that lie on it. None while the samples
    cannot fix an ellipsoid (too few, or too little of the sphere)."""
    sample = raw[:: max(1, len(raw) // LIVE_FIT_SAMPLES)]
    if len(sample) < 50:
        return None
    try:
        fit = li_griffiths(sample)
        # a glitch would set the figure for the rest of the capture: refit without what lies
        # beyond REJECT_SIGMA, as the default fit drops it too
        residuals = np.linalg.norm(sample @ fit.A.T + fit.b, axis=1) - 1
        sample = sample[np.abs(residuals) <= REJECT_SIGMA * max(robust_sigma(residuals), 1e-9)]
        fit = li_griffiths(sample)
    except DegenerateDataError:
        return None
    norms = np.linalg.norm(sample @ fit.A.T + fit.b, axis=1)
    drift = drift_within(sample, fit.A, fit.b)
    return LiveQuality(
        fit_error_pct=float(100 * np.sqrt(np.mean((norms - 1) ** 2))),
        drift_pct=drift["change_pct"],
        drifting=drifted(drift),
        offset_shift_pct=None
        if drift["offset_shift_pct"] is None
        else float(np.linalg.norm(drift["offset_shift_pct"])),
        offset_moving=offset_moved(drift),
    )
