"""The public recordings of ../shared/data that the tests and `make bench` hold results against."""

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Magneto 1.4's published answers for two ICM-20948 recordings: (recording, Magneto's output)
MAGNETO = {
    "mag": ("icm_20948_cal_mag.csv", "cal_mag_1.lis"),
    "accel": ("icm_20948_cal_acc.csv", "cal_acc_1.lis"),
}
TUMBLES = [
    ("ece167-bno055/AccelUncal.csv", "accel"),
    ("ece167-bno055/MagUncal.csv", "mag"),
    ("icm20948-magneto/icm_20948_cal_acc.csv", "accel"),
    ("icm20948-magneto/icm_20948_cal_mag.csv", "mag"),
    ("icm20948-magneto/mag3_raw.csv", "mag"),
]

# the course's tumbles after the student's own correction: norms 35..1013 mg and 130..625
# counts, fitted by no ellipsoid; measured in `make bench`, held to no target
CORRECTED = [
    ("ece167-bno055/AccelCal.csv", "accel"),
    ("ece167-bno055/MagCal.csv", "mag"),
]


def real_data_dir() -> Path:
    """$TUMBLECAL_REAL_DATA, else ../shared/data beside the project."""
    return Path(os.environ.get("TUMBLECAL_REAL_DATA", ROOT.parent / "shared" / "data"))
