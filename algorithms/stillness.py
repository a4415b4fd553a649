"""Which accelerometer samples were taken at rest, and how far to trust the moving ones.

References
----------
.. [1] D. Tedaldi, A. Pretto, E. Menegatti, "A robust and easy to implement method for IMU
   calibration without external equipments", ICRA 2014: static intervals by a sliding-window
   variance against a multiple of the noise floor.
.. [2] PX4 accelerometer calibration: still when the dispersion stays under 0.25 m/s^2 for 1.3 s.
"""

from dataclasses import dataclass

import numpy as np
import scipy
from numpy.typing import NDArray

MIN_NOISE = 1e-4  # of the field's magnitude


@dataclass(frozen=True)
class StillnessOptions:
    """Window and thresholds of the detector; the noise floor is the 10th percentile window.

    The threshold is the floor times `floor_factor`, kept between the absolute threshold and the
    ceiling (both as shares of the field's magnitude).
    """

    window_s: float = 0.25  # shorter than the shortest hold worth keeping
    floor_factor: float = 1.5  # [1] uses a multiple of the rest spread; windows at rest vary ~10%
    absolute_threshold: float = 0.025  # of the field's magnitude, as [2]'s 0.25 m/s^2
    # a window whose axes spread half the field swings through tens of degrees: in a recording
    # moving throughout, the calmest tenth must not pass for holds
    ceiling_threshold: float = 0.5
    min_hold_s: float = 0.2

    def to_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


def window_std(samples: NDArray[np.float64], window: int) -> NDArray[np.float64]:
    """RMS over axes of each axis's standard deviation in a centred window (n,)."""
    mean = scipy.ndimage.uniform_filter1d(samples, window, axis=0, mode="nearest")
    mean_square = scipy.ndimage.uniform_filter1d(samples * samples, window, axis=0, mode="nearest")
    return np.sqrt(np.clip(mean_square - mean * mean, 0, None).sum(axis=1))


def window_spread(
    samples: NDArray[np.float64], rate_hz: float, options: StillnessOptions | None = None
) -> NDArray[np.float64]:
    """The detector's measure of motion (n,): `window_std` over a `window_s` window."""
    window_s = (options or StillnessOptions()).window_s
    return window_std(samples, max(3, round(window_s * rate_hz)))


def noise_floor(spread: NDArray[np.float64]) -> float:
    """The spread of the calmest tenth of windows: the noise at rest."""
    return float(np.percentile(spread, 10))


# at rest a window spreads about as far as neighbouring samples differ (1.3 times on the
# course's AccelUncal.csv): calmest windows spreading over this many times that are a motion's
NEVER_RESTED_RATIO = 2.0


def rest_floor(spread: NDArray[np.float64], steps: NDArray[np.float64]) -> float:
    """The noise at rest: the calmest tenth of windows' spread, unless that is motion.

    `steps` are neighbouring samples' absolute differences (n - 1, 3). A sensor turned steadily
    throughout never rests, and its calmest windows spread by the turn: half of a tumble
    turned at 75 deg/s passed as held still. Its noise then shows in the steps (their median,
    so turns between holds do not count), far below the calmest windows' spread."""
    floor = noise_floor(spread)
    if len(steps) < 2:
        return floor
    sigma = 1.4826 * np.median(steps, axis=0) / np.sqrt(2)
    step = float(np.sqrt(np.sum(sigma**2)))
    return step if NEVER_RESTED_RATIO * step < floor else floor


def motion_weights(spread: NDArray[np.float64], magnitude: float) -> NDArray[np.float64]:
    """Each sample's weight in a tumble fit (n,), the inverse of its residual's variance, largest 1.

    `spread` is the samples' `window_spread`; `magnitude` the field's magnitude in their unit.

    At rest a window's spread is the noise of three axes, so the floor gives a radial residual's
    noise variance as floor^2 / 3. A moving sensor adds its own acceleration to gravity, and the
    spread beyond the floor measures that motion: a sample's residual varies about as
    floor^2 / 3 + (spread^2 - floor^2). Weighted so, still holds set the fit, and moving samples
    tell it about orientations the holds missed.
    """
    # quantised holds can spread exactly 0: no sensor is quieter than 1e-4 of its field
    floor = max(noise_floor(spread), MIN_NOISE * magnitude)
    variance = floor**2 / 3 + np.maximum(spread**2 - floor**2, 0)
    return np.min(variance) / variance


def static_mask(
    samples: NDArray[np.float64],
    rate_hz: float,
    magnitude: float,
    options: StillnessOptions | None = None,
    spread: NDArray[np.float64] | None = None,
) -> NDArray[np.bool_]:
    """Mask (n,) of samples at rest: windowed spread under the threshold, held long enough.

    Parameters
    ----------
    samples : (n, 3) float array, any unit (counts or g)
    rate_hz : sample rate
    magnitude : the field's magnitude in the samples' unit (|gravity| in counts for raw data)
    spread : the samples' `window_spread` with these options, where the caller has it already
    """
    options = options or StillnessOptions()
    if spread is None:
        spread = window_spread(samples, rate_hz, options)
    floor = rest_floor(spread, np.abs(np.diff(samples, axis=0)))
    threshold = min(
        max(options.floor_factor * floor, options.absolute_threshold * magnitude),
        options.ceiling_threshold * magnitude,
    )
    still = spread <= threshold
    min_run = max(1, round(options.min_hold_s * rate_hz))
    edges = np.flatnonzero(np.diff(np.concatenate([[0], still.astype(np.int8), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if stop - start < min_run:
            still[start:stop] = False
    return still


def rate_from_times(t_s: NDArray[np.float64] | None, default_hz: float) -> float:
    """Median sample rate of timestamps, or `default_hz` where there are none."""
    if t_s is None or len(t_s) < 2:
        return default_hz
    steps = np.diff(t_s)
    steps = steps[steps > 0]
    return float(1 / np.median(steps)) if len(steps) else default_hz
