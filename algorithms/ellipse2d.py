"""Step 1 of the lab: a 2D ellipse mapped onto a circle of known radius.

References
----------
.. [1] UCSC ECE 167 Lab 3, "2D ellipse calibration": least squares with rows [x, y^2, y, 1].
"""

import numpy as np
from numpy.typing import ArrayLike

from tumblecal.algorithms.checks import as_samples, require_samples
from tumblecal.algorithms.errors import DegenerateDataError
from tumblecal.algorithms.ils import iterated_least_squares
from tumblecal.algorithms.metrics import norm_metrics
from tumblecal.algorithms.result import Algorithm, Calibration


def fit_ellipse_lab(xy: ArrayLike, radius: float = 1.0) -> Calibration:
    """The lab's axis-aligned ellipse fit, `x_hat = (x - x0)/a`, `y_hat = (y - y0)/b`.

    Solves `[x, y^2, y, 1] z = -x^2` (Eq. 1 of [1]) with
    `z = [-2 x0, k, -2 k y0, x0^2 + k y0^2 - a^2 R^2]`, `k = a^2 / b^2`.

    Parameters
    ----------
    xy : (n, 2) array-like, the ellipse samples
    radius : R, the radius of the circle the samples should lie on
    """
    points = as_samples(xy, "ellipse samples", columns=2)
    require_samples(len(points), 5, "ellipse samples", "2D ellipse fit")
    x, y = points.T
    design = np.column_stack([x, y * y, y, np.ones_like(x)])
    z, *_ = np.linalg.lstsq(design, -x * x, rcond=None)
    k = z[1]
    if k <= 0:
        raise DegenerateDataError(
            "the samples do not lie on an ellipse (a^2/b^2 <= 0): record a full turn of the sensor"
        )
    x0 = -z[0] / 2
    y0 = -z[2] / (2 * k)
    a_squared = (x0 * x0 + k * y0 * y0 - z[3]) / radius**2
    if a_squared <= 0:
        raise DegenerateDataError("the fitted ellipse has no real axes: record a full turn")
    a = float(np.sqrt(a_squared))
    b = float(a / np.sqrt(k))
    A = np.diag([1 / a, 1 / b])
    offset = np.array([-x0 / a, -y0 / b])
    corrected = points @ A.T + offset
    return Calibration(
        sensor="xy",
        A=A,
        b=offset,
        raw_unit="input",
        unit="radius units",
        reference_magnitude=radius,
        algorithm=Algorithm("lab-ellipse-2d", {"radius": radius}),
        metrics={"train": norm_metrics(corrected, radius)},
        details={"x0": float(x0), "y0": float(y0), "a": a, "b": b},
    )


def fit_ellipse_iterated(
    xy: ArrayLike, radius: float = 1.0, max_iterations: int = 20
) -> Calibration:
    """The course's iterated 2D fit (CalibrateEllipseData2D): a full 2x2 map, rotation included."""
    points = as_samples(xy, "ellipse samples", columns=2)
    require_samples(len(points), 6, "ellipse samples", "iterated 2D ellipse fit")
    solution = iterated_least_squares(points, max_iterations=max_iterations)
    A = radius * solution.A
    offset = radius * solution.b
    corrected = points @ A.T + offset
    return Calibration(
        sensor="xy",
        A=A,
        b=offset,
        raw_unit="input",
        unit="radius units",
        reference_magnitude=radius,
        algorithm=Algorithm("ils-2d", {"radius": radius, "max_iterations": max_iterations}),
        metrics={
            "train": norm_metrics(corrected, radius),
            "fit": {"iterations": solution.iterations, "converged": solution.converged},
        },
    )
