"""A magnetometer whose axes are not the accelerometer's, calibrated into the accelerometer's.

An ICM-20948's or MPU-9250's magnetometer is a die of its own, mounted turned [1]: each axis of
the field in the accelerometer's frame is a signed axis of the magnetometer as logged. A name
such as "x, -y, -z" lists, for the accelerometer's x, y and z, the magnetometer's axis that
points so; the dip check (`metrics.axes_check`) names the turn this way, and `in_axes` folds it
into a calibration, so `corrected = A @ raw + b` maps the magnetometer's own counts into the
accelerometer's axes and a fusion reads the two sensors alike.

References
----------
.. [1] InvenSense ICM-20948 datasheet, orientation of axes: the AK09916 magnetometer's y and z
   point opposite the accelerometer's; the MPU-9250's AK8963 has x and y swapped and z reversed.
"""

import itertools
import re
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.result import Calibration

# the 24 ways a die can be mounted turned to another, each (axes, signs): axis i of the other's
# frame is signs[i] times axis axes[i] of this one. Rotations only: a mirrored frame reverses
# the field, which moves the dip to 180 deg less and leaves its spread as it was
SIGNED_AXES = tuple(
    (axes, signs)
    for axes in itertools.permutations(range(3))
    for signs in itertools.product((1, -1), repeat=3)
    if round(np.linalg.det(np.eye(3)[list(axes)] * np.array(signs)[:, None])) == 1
)
_SIGNED_AXIS = re.compile(r"^[+-]?[xyz]$")


def axes_name(axes: tuple[int, ...], signs: tuple[int, ...]) -> str:
    """A turn's name: "x, -y, -z" for axes (0, 1, 2) and signs (1, -1, -1)."""
    return ", ".join(
        f"{'-' if sign < 0 else ''}{'xyz'[axis]}" for axis, sign in zip(axes, signs, strict=True)
    )


def axes_matrix(name: str) -> NDArray[np.float64]:
    """The signed permutation P (3, 3) that `name` ("x,-y,-z", spaces optional) stands for:
    row i holds the sign at the column of the axis named i-th, so P @ v reads v in the other
    frame."""
    parts = [part.strip().lower() for part in name.split(",")]
    letters = [part[-1:] for part in parts]
    if sorted(letters) != ["x", "y", "z"] or not all(_SIGNED_AXIS.match(part) for part in parts):
        raise CalibrationError(
            f"axes {name!r} must name each of x, y and z once, each with a sign or none: "
            "e.g. x,-y,-z (what the dip check's warning names)"
        )
    P = np.zeros((3, 3))
    for row, (part, letter) in enumerate(zip(parts, letters, strict=True)):
        P[row, "xyz".index(letter)] = -1.0 if part.startswith("-") else 1.0
    return P


def canonical_axes(name: str) -> str:
    """`name` as the dip check writes it ("x, -y, -z"), once checked."""
    return _matrix_name(axes_matrix(name))


def then_axes(first: str, then: str) -> str:
    """The one turn that reads the magnetometer as `first`, then that as `then`: the name of
    P_then @ P_first. A dip check of a calibration already turned by `first` names `then`."""
    return _matrix_name(axes_matrix(then) @ axes_matrix(first))


def _matrix_name(P: NDArray[np.float64]) -> str:
    columns = np.argmax(np.abs(P), axis=1)
    return axes_name(
        tuple(columns), tuple(int(P[row, column]) for row, column in enumerate(columns))
    )


def in_axes(calibration: Calibration, name: str) -> Calibration:
    """The magnetometer's `calibration` with its corrected field read in the accelerometer's
    axes `name`: A and b become P @ A and P @ b, and their standard errors are moved with them
    (a signed permutation moves each entry whole). Norms, and so every metric, are unchanged."""
    P = axes_matrix(name)
    metrics = dict(calibration.metrics)
    fit = dict(metrics.get("fit", {}))
    errors = fit.get("parameter_std_errors")
    if errors is not None:
        fit["parameter_std_errors"] = {
            key: (np.abs(P) @ np.asarray(value)).tolist() for key, value in errors.items()
        }
        metrics["fit"] = fit
    return replace(
        calibration,
        A=P @ calibration.A,
        b=P @ calibration.b,
        metrics=metrics,
        details={
            **calibration.details,
            "axes": canonical_axes(name),
            "axes_note": "corrected in the accelerometer's axes: its x, y, z are these axes of "
            "the magnetometer; A and b are the fit's, turned so (P @ A, P @ b)",
        },
    )
