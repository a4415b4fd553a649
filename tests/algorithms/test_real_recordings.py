"""Real recordings: held against Magneto's published answer and against the other methods."""

import numpy as np
import pytest

from tumblecal.algorithms.tables import read_table
from tumblecal.algorithms.tumble import TumbleOptions, fit_tumble

# Magneto 1.4's answers (cal_mag_1.lis, cal_acc_1.lis): Hcalc = Ainv @ (H - B), Hm the norm
MAGNETO = {
    "mag": (
        "icm_20948_cal_mag.csv",
        [-156.70, -52.79, -141.07],
        [[1.12823, -0.01142, 0.00980], [-0.01142, 1.09539, 0.00927], [0.00980, 0.00927, 1.10625]],
        369.4,
    ),
    "accel": (
        "icm_20948_cal_acc.csv",
        [79.60, -18.56, 383.31],
        [[1.00847, 0.00470, -0.00428], [0.00470, 1.00846, -0.00328], [-0.00428, -0.00328, 0.99559]],
        16604.0,
    ),
}


@pytest.mark.parametrize("sensor", sorted(MAGNETO))
def test_corrected_norms_agree_with_magneto(real_data, sensor: str) -> None:
    name, B, Ainv, Hm = MAGNETO[sensor]
    raw = read_table(real_data / "icm20948-magneto" / name).data
    ours = fit_tumble(
        raw, sensor, Hm, "counts", TumbleOptions(holdout=0)
    )  # all samples, as Magneto
    magneto = (raw - B) @ np.array(Ainv).T
    ratio = np.linalg.norm(ours.apply(raw), axis=1) / np.linalg.norm(magneto, axis=1) - 1
    assert 100 * np.sqrt(np.mean(ratio**2)) < 0.5


TUMBLES = [
    ("ece167-bno055/AccelUncal.csv", "accel"),
    ("ece167-bno055/MagUncal.csv", "mag"),
    ("icm20948-magneto/icm_20948_cal_acc.csv", "accel"),
    ("icm20948-magneto/icm_20948_cal_mag.csv", "mag"),
    ("icm20948-magneto/mag3_raw.csv", "mag"),
]


@pytest.mark.parametrize(("path", "sensor"), TUMBLES)
def test_default_validates_no_worse_than_the_plain_methods(
    real_data, path: str, sensor: str
) -> None:
    raw = read_table(real_data / path).data[:, :3]
    rms = {}
    for method in ("default", "ils", "li-griffiths", "minmax"):
        result = fit_tumble(raw, sensor, 1.0, "normalised", TumbleOptions(method=method))
        rms[method] = result.metrics["validation"]["norm_rms_pct"]
    # within 1% of the best plain method on every recording (measured: at most 0.4% worse)
    assert rms["default"] <= min(rms["ils"], rms["li-griffiths"], rms["minmax"]) * 1.01, rms
