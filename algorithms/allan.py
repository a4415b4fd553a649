"""The overlapping Allan deviation of a gyroscope's rest, and the noise terms read off it.

References
----------
.. [1] IEEE Std 952-1997, Annex C; overlapping Allan deviation as in allantools (A. Wallin):
   angle random walk N = sigma(1 s) on the -1/2 slope, bias instability B = min sigma / 0.664,
   rate random walk K = sigma(3 s) on the +1/2 slope.
"""

from typing import Any

import numpy as np
from numpy.typing import NDArray


def allan_deviation(
    rates: NDArray[np.float64], rate_hz: float, points: int = 40
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Overlapping Allan deviation ([1], Eq. C.13) of rates (n,) or (n, d) at log-spaced taus.

    Returns tau (k,) seconds and sigma (k, d) in the rates' unit.
    """
    samples = rates.reshape(len(rates), -1)
    n = len(samples)
    theta = np.concatenate([np.zeros((1, samples.shape[1])), np.cumsum(samples, axis=0)]) / rate_hz
    m_values = np.unique(np.logspace(0, np.log10(max((n - 1) // 2, 1)), points).astype(int))
    sigma = []
    for m in m_values:
        tau = m / rate_hz
        second_difference = theta[2 * m :] - 2 * theta[m:-m] + theta[: -2 * m]
        sigma.append(np.sqrt(np.mean(second_difference**2, axis=0) / (2 * tau * tau)))
    return m_values / rate_hz, np.array(sigma)


def _line_at(
    tau: NDArray[np.float64], sigma: NDArray[np.float64], slope: float, at: float
) -> float | None:
    """sigma at `at` of the slope-`slope` line through the points whose local slope is closest."""
    positive = sigma > 0
    tau, sigma = tau[positive], sigma[positive]
    if len(tau) < 3:
        return None
    local = np.gradient(np.log(sigma), np.log(tau))
    near = np.abs(local - slope) < 0.25
    if not near.any():
        return None
    intercept = np.mean(np.log(sigma[near]) - slope * np.log(tau[near]))
    return float(np.exp(intercept + slope * np.log(at)))


# the numbers are read off taus the rest holds this many times: the deviation at a tau of a
# few clusters is off by half or more, and the lowest of a noisy tail (which bias instability
# reads) lands far below the curve: a tenth of it, on a simulated minute's rest read to half
MIN_CLUSTERS = 9


def allan_summary(rates_dps: NDArray[np.float64], rate_hz: float) -> dict[str, Any]:
    """Angle random walk (deg/sqrt(h)), bias instability (deg/h) and rate random walk per axis,
    read off the taus of at least MIN_CLUSTERS clusters.

    Bias instability is the lowest deviation read; where that is at the longest tau read, the
    curve is still falling there (`bias_instability_floor_reached` false): its flat part lies
    further out, lower, and the number is an upper bound.
    """
    if len(rates_dps) < 16:
        return {}
    tau, sigma = allan_deviation(rates_dps, rate_hz)
    read = tau * rate_hz <= len(rates_dps) / MIN_CLUSTERS
    arw, bias_instability, floor_reached, rrw = [], [], [], []
    for axis in range(sigma.shape[1]):
        s = sigma[read, axis]
        n_value = _line_at(tau[read], s, -0.5, 1.0)
        k_value = _line_at(tau[read], s, 0.5, 3.0)
        arw.append(None if n_value is None else 60 * n_value)  # deg/sqrt(s) -> deg/sqrt(h)
        lowest = int(np.argmin(s))
        bias_instability.append(float(s[lowest] / 0.664 * 3600))
        floor_reached.append(lowest < len(s) - 1)
        rrw.append(k_value)
    return {
        "tau_s": tau.tolist(),
        "adev_dps": sigma.tolist(),
        "read_to_tau_s": float(tau[read][-1]),
        "arw_deg_per_sqrt_h": arw,
        "bias_instability_deg_per_h": bias_instability,
        "bias_instability_floor_reached": floor_reached,
        "rrw_dps_per_sqrt_s": rrw,
    }
