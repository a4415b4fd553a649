"""The course's iterated least squares (Dorveaux et al. 2009), in any dimension.

References
----------
.. [1] E. Dorveaux, D. Vissiere, A.-P. Martin, N. Petit, "Iterative calibration method for inertial
   and magnetic sensors", IEEE CDC 2009.
.. [2] UCSC ECE 167 Lab 3, CalibrateEllipsoidData3D and CalibrateEllipseData2D.
"""

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, eq=False)
class IlsSolution:
    """A map `corrected = A @ raw + b` onto the unit sphere, and how the iteration went."""

    A: NDArray[np.float64]
    b: NDArray[np.float64]
    iterations: int
    converged: bool
    step_norm: float


def ils_step(corrected: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One step: the affine map sending each sample to its own direction, least squares.

    The 3N x 12 system of [1] is block diagonal: it is d problems of size N x (d+1) that share one
    design matrix `[x 1]`, solved here through one d x d normal matrix of the centred samples
    and d right-hand sides.

    Parameters
    ----------
    corrected : (n, d) float array, the samples as currently corrected

    Returns
    -------
    M : (d, d) and c : (d,) with `M @ x + c ~= x / |x|`
    """
    return _ils_step_columns(np.ascontiguousarray(corrected.T))


def _ils_step_columns(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """`ils_step` on samples stored as columns (d, n): every pass is then a contiguous BLAS call."""
    n = x.shape[1]
    targets = x / np.sqrt(np.einsum("ij,ij->j", x, x))
    # centring splits off the column of ones: M from the d x d covariance of the samples and
    # their cross-covariance with the targets, then c = mean(targets) - M mean(x). Both come
    # from moments, with no centred copy: the samples are centred near 0 from the first step
    # (b starts at -mean(raw)), so the moments lose nothing to cancellation
    mean_x = x.mean(axis=1)
    mean_t = targets.mean(axis=1)
    covariance = x @ x.T / n - np.outer(mean_x, mean_x)
    cross = x @ targets.T / n - np.outer(mean_x, mean_t)
    M = np.linalg.solve(covariance, cross).T
    return M, mean_t - M @ mean_x


def iterated_least_squares(
    raw: NDArray[np.float64], max_iterations: int = 20, tolerance: float = 1e-7
) -> IlsSolution:
    """Fit `A @ raw + b` onto the unit sphere by the course's iteration ([1] Sec. III, [2]).

    Start from `A = I`, `b = -mean(raw)`; each step maps the corrected samples to their directions
    and composes the step into A and b. Stops when the step is the identity to `tolerance`, or after
    `max_iterations` steps (the course uses 2 to 20).

    Parameters
    ----------
    raw : (n, d) float array, counts
    """
    d = raw.shape[1]
    columns = np.ascontiguousarray(raw.T)
    A = np.eye(d)
    b = -raw.mean(axis=0)
    step_norm = np.inf
    iterations = 0
    for iterations in range(1, max_iterations + 1):  # noqa: B007 - the count is reported
        M, c = _ils_step_columns(A @ columns + b[:, None])
        A = M @ A
        b = M @ b + c
        step_norm = float(np.linalg.norm(M - np.eye(d)) + np.linalg.norm(c))
        if step_norm < tolerance:
            break
    return IlsSolution(
        A=A, b=b, iterations=iterations, converged=step_norm < tolerance, step_norm=step_norm
    )
