"""Other tools' calibrations, converted to tumblecal's `corrected = A @ raw + b`.

References
----------
.. [1] Magneto 1.4 (Li and Griffiths fit): prints bias B and matrix Ainv, `Hcalc = Ainv (H - B)`,
   scaled to the expected field norm Hm.
"""

import re

import numpy as np

from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.result import Algorithm, Calibration

_NUMBER = r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?"


def parse_magneto_output(text: str, sensor: str, source: str = "Magneto output") -> Calibration:
    """Magneto's printed answer [1] as a Calibration: `A = Ainv`, `b = -Ainv @ B`, F = Hm."""
    bias = re.search(r"Combined bias vector B:\s*((?:" + _NUMBER + r"\s+){3})", text)
    matrix = re.search(
        r"Correction matrix Ainv, using Hm=\s*(" + _NUMBER + r"):\s*((?:" + _NUMBER + r"\s+){9})",
        text,
    )
    if bias is None or matrix is None:
        raise CalibrationError(
            f"{source}: no 'Combined bias vector B' and 'Correction matrix "
            "Ainv' found; is this Magneto's output?"
        )
    B = np.array(bias.group(1).split(), dtype=float)
    Ainv = np.array(matrix.group(2).split(), dtype=float).reshape(3, 3)
    return Calibration(
        sensor=sensor,
        A=Ainv,
        b=-Ainv @ B,
        raw_unit="counts",
        unit="counts (normalised to Hm)",
        reference_magnitude=float(matrix.group(1)),
        algorithm=Algorithm("magneto-1.4", {"source": source}),
    )
