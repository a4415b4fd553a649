"""What changed between two calibrations, per parameter and in what they do to the data."""

from collections.abc import Mapping
from typing import Any

import numpy as np

from tumblecal.algorithms.ellipsoid import UnitSphereMap, norm_change

GYRO_TEST_RATE_DPS = 100.0  # gyro calibrations are compared on turns at this rate
DIRECTIONS = 2000
SENSOR_IDENTITY = ("driver", "chip_ids", "chip_id", "seed")  # what tells two sensors apart


def counts_read_at(calibration: Mapping[str, Any], sensor: str) -> float | None:
    """The counts per unit the calibration's raw values of `sensor` are in, where it says."""
    value = calibration.get("device", {}).get("counts_per_unit", {}).get(sensor)
    return None if value is None else float(value)


def diff_calibrations(first: Mapping[str, Any], second: Mapping[str, Any]) -> dict[str, Any]:
    """Per sensor in both files: A and b differences, and how their corrected norms differ
    (`same`: A, b and the axes they correct into are equal to the bit).

    The norms are compared on raw values that `first` maps onto evenly spread directions at the
    reference magnitude (and the other way round): the RMS and largest of `|y2| / |y1| - 1`.
    """
    devices = first.get("device", {}), second.get("device", {})
    result: dict[str, Any] = {
        "sensors": {},
        "only_in_first": [],
        "only_in_second": [],
        # what of the device differs: A and b of two sensors say nothing of either's change
        "device_changes": [
            key for key in SENSOR_IDENTITY if devices[0].get(key) != devices[1].get(key)
        ],
    }
    one, two = first.get("sensors", {}), second.get("sensors", {})
    result["only_in_first"] = sorted(set(one) - set(two))
    result["only_in_second"] = sorted(set(two) - set(one))
    for name in sorted(set(one) & set(two)):
        A1, b1 = np.array(one[name]["A"], float), np.array(one[name]["b"], float)
        A2, b2 = np.array(two[name]["A"], float), np.array(two[name]["b"], float)
        magnitude = one[name].get("reference_magnitude") or GYRO_TEST_RATE_DPS
        maps = UnitSphereMap(A1, b1), UnitSphereMap(A2, b2)
        both = np.concatenate(
            [
                norm_change(*maps, magnitude, DIRECTIONS),
                norm_change(*maps[::-1], magnitude, DIRECTIONS),
            ]
        )
        axes = [one[name].get("details", {}).get("axes"), two[name].get("details", {}).get("axes")]
        result["sensors"][name] = {
            "same": bool(np.array_equal(A1, A2) and np.array_equal(b1, b2) and axes[0] == axes[1]),
            "unit": one[name].get("unit"),
            "A_change": (A2 - A1).tolist(),
            "A_change_max_relative": float(np.max(np.abs(A2 - A1)) / np.max(np.abs(A1))),
            "b_change": (b2 - b1).tolist(),
            "norm_difference_rms_pct": float(100 * np.sqrt(np.mean(both**2))),
            "norm_difference_max_pct": float(100 * np.max(np.abs(both))),
            "algorithms": [one[name]["algorithm"]["name"], two[name]["algorithm"]["name"]],
            "axes": axes,  # what each corrects into (`axes.in_axes`): None, the sensor's own
            # raw values in other units: A and b differ by their ratio, the norms by as much
            "counts_per_unit": [counts_read_at(first, name), counts_read_at(second, name)],
        }
    return result
