"""Ellipsoid fits that map raw 3D samples onto the unit sphere: `|A @ raw + b| = 1`.

Every fit here returns a symmetric positive-definite A. A tumble fit is defined only up to a
rotation (any R @ A fits as well); the symmetric choice is the one with no rotation in it.

References
----------
.. [1] Q. Li, J. G. Griffiths, "Least squares ellipsoid specific fitting", GMAP 2004.
.. [2] ArduPilot CompassCalibrator: the radial residual `r - |S (x + o)|`, Levenberg-Marquardt.
.. [3] P. J. Huber, "Robust Statistics" (IRLS); the Cauchy weight `1 / (1 + (r/c)^2)`.
.. [4] Magneto 1.4: samples beyond k sigma dropped before the final fit.
"""

from dataclasses import dataclass

import numpy as np
import scipy
from numpy.typing import NDArray

from tumblecal.algorithms.errors import DegenerateDataError

MODEL_PARAMETERS = {"ellipsoid": 9, "diag": 6, "sphere": 4}
CAUCHY_TUNING = 1.5  # x sigma; tighter than the 95%-efficient 2.385: disturbances are common
REJECT_SIGMA = 4.0
# the largest standard error of a centre, in field radii, that a fit's samples fix it to: a
# tumble fixes its centre to under 1%; a rest's blob of noise, or an arc, leaves it loose
MAX_CENTRE_ERROR = 0.1
GEOMETRIC_SUBSET = 50_000
# the polish starts at the optimum of a subset or of the robust loss: a relative cost change of
# 1e-6 is a parameter change of a thousandth of its standard error
POLISH_TOLERANCE = 1e-6  # converge on a subset, then polish on every sample


@dataclass(frozen=True, eq=False)
class UnitSphereMap:
    """`A @ raw + b` lands on the unit sphere; A symmetric (3, 3), b (3,)."""

    A: NDArray[np.float64]
    b: NDArray[np.float64]
    iterations: int = 0
    converged: bool = True
    robust_scale: float | None = None
    outliers: int = 0


def symmetric_form(A: NDArray[np.float64], b: NDArray[np.float64]) -> UnitSphereMap:
    """The same correction with A symmetric: `A = R @ P` gives `|P x + R^T b| = |A x + b|`."""
    R, P = scipy.linalg.polar(A)
    return UnitSphereMap(A=(P + P.T) / 2, b=R.T @ b)


def normalisation(raw: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """Centre and RMS radius used to condition the fits (the answer does not depend on them)."""
    centre = raw.mean(axis=0)
    # from the moments, one pass and no centred copy; its rounding, ~1e-8 of |centre|, is far
    # under any spread a sensor's counts can have
    spread = float(np.einsum("ij,ij->", raw, raw)) / len(raw) - float(centre @ centre)
    scale = float(np.sqrt(max(spread, 0.0)))
    if scale <= 1e-6 * float(np.abs(centre).max()) or scale == 0:
        raise DegenerateDataError("all samples are identical: move the sensor through a tumble")
    return centre, scale


def from_normalised(
    A: NDArray[np.float64], b: NDArray[np.float64], centre: NDArray[np.float64], scale: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Undo `x = (raw - centre) / scale` in `A @ x + b`."""
    A_raw = A / scale
    return A_raw, b - A_raw @ centre


def sphere_fit(raw: NDArray[np.float64]) -> UnitSphereMap:
    """Algebraic sphere fit `|x|^2 = 2 c . x + (r^2 - |c|^2)`, linear least squares."""
    centre0, scale = normalisation(raw)
    x = (raw - centre0) / scale
    design = np.column_stack([2 * x, np.ones(len(x))])
    solution, *_ = np.linalg.lstsq(design, np.sum(x * x, axis=1), rcond=None)
    c = solution[:3]
    radius_squared = solution[3] + c @ c
    if radius_squared <= 0:
        raise DegenerateDataError("no sphere fits these samples: record a full tumble")
    radius = np.sqrt(radius_squared)
    A, b = from_normalised(np.eye(3) / radius, -c / radius, centre0, scale)
    return UnitSphereMap(A=A, b=b)


def li_griffiths(raw: NDArray[np.float64]) -> UnitSphereMap:
    """Direct ellipsoid-specific least squares [1] (the fit Magneto uses).

    Fits the quadric `v . [x^2, y^2, z^2, 2yz, 2xz, 2xy, 2x, 2y, 2z, 1] = 0` under the constraint
    `4J - I^2 = 1` (Eq. 11 with k = 4), via the generalised eigenproblem of Eq. 15.
    """
    centre0, scale = normalisation(raw)
    x, y, z = ((raw - centre0) / scale).T
    D = np.column_stack(
        [x * x, y * y, z * z, 2 * y * z, 2 * x * z, 2 * x * y, 2 * x, 2 * y, 2 * z, np.ones_like(x)]
    )
    S = D.T @ D
    S11, S12, S22 = S[:6, :6], S[:6, 6:], S[6:, 6:]
    C1 = np.zeros((6, 6))
    C1[:3, :3] = np.ones((3, 3)) - 2 * np.eye(3)  # k/2 - 1 = 1 off the diagonal, -1 on it
    C1[3:, 3:] = -4 * np.eye(3)  # -k on the cross terms
    try:
        reduced = S11 - S12 @ np.linalg.solve(S22, S12.T)
        eigenvalues, eigenvectors = np.linalg.eig(np.linalg.solve(C1, reduced))
    except np.linalg.LinAlgError as error:
        raise DegenerateDataError(
            "the ellipsoid fit is singular: the samples do not span three dimensions; "
            "rotate the sensor about all three axes"
        ) from error
    v1 = np.real(eigenvectors[:, np.argmax(np.real(eigenvalues))])
    v2 = -np.linalg.solve(S22, S12.T @ v1)
    a, b, c, f, g, h = v1
    Q = np.array([[a, h, g], [h, b, f], [g, f, c]])
    p = v2[:3]
    d = v2[3]
    try:
        centre = -np.linalg.solve(Q, p)
    except np.linalg.LinAlgError as error:
        raise DegenerateDataError(
            "the fitted quadric has no centre: record a full tumble"
        ) from error
    M = Q / (centre @ Q @ centre - d)
    eigen_m, vectors_m = np.linalg.eigh((M + M.T) / 2)
    if np.any(eigen_m <= 0):
        raise DegenerateDataError(
            "the direct fit is not an ellipsoid (the samples cover too little of the sphere): "
            "rotate the sensor through more orientations"
        )
    W = vectors_m @ np.diag(np.sqrt(eigen_m)) @ vectors_m.T
    A, b_vec = from_normalised(W, -W @ centre, centre0, scale)
    return UnitSphereMap(A=A, b=b_vec)


def _jacobian(
    x: NDArray[np.float64],
    u: NDArray[np.float64],
    model: str,
    out: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """d|A x + b| / d(parameters) for the model's parameterisation, (parameters, samples).

    Samples x and directions u are (3, n), and J is one parameter per row, so every pass over a
    long recording is contiguous. `out` is reused across iterations: allocating tens of MB anew
    each time costs more than the arithmetic.
    """
    if model == "ellipsoid":  # symmetric A: S00 S01 S02 S11 S12 S22, then b
        pairs = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
    elif model == "diag":
        pairs = [(0, 0), (1, 1), (2, 2)]
    else:
        pairs = []
    shape = (len(pairs) + (model == "sphere") + 3, x.shape[1])
    J = np.empty(shape) if out is None or out.shape != shape else out
    for row, (j, k) in enumerate(pairs):
        np.multiply(u[j], x[k], out=J[row])
        if j != k:  # an off-diagonal term appears twice; the last row is scratch until filled
            np.multiply(u[k], x[j], out=J[-1])
            J[row] += J[-1]
    if model == "sphere":
        np.einsum("ij,ij->j", u, x, out=J[0])
    J[-3:] = u
    return J


def pack(A: NDArray[np.float64], b: NDArray[np.float64], model: str) -> NDArray[np.float64]:
    """Parameter vector of a symmetric A and b for `model` (the inverse of `unpack`)."""
    if model == "ellipsoid":
        head = A[np.triu_indices(3)]
    elif model == "diag":
        head = np.diag(A).copy()
    else:
        head = np.array([np.trace(A) / 3])
    return np.concatenate([head, b])


def unpack(p: NDArray[np.float64], model: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(A, b) from a parameter vector of `model`."""
    if model == "ellipsoid":
        A = np.zeros((3, 3))
        A[np.triu_indices(3)] = p[:6]
        A = A + np.triu(A, 1).T
    elif model == "diag":
        A = np.diag(p[:3])
    else:
        A = p[0] * np.eye(3)
    return A, p[-3:].copy()


def radial_residuals(
    x: NDArray[np.float64], A: NDArray[np.float64], b: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Residuals `|A x + b| - 1` (n,) and corrected directions (3, n) of samples x (3, n).

    A sample corrected to the origin points nowhere: its direction is 0, not NaN (an arc's
    sphere fit centres on its middle sample, which the fit's standard errors then met)."""
    y = A @ x + b[:, None]
    norms = np.sqrt(np.einsum("ij,ij->j", y, y))
    return norms - 1.0, y / np.where(norms > 0, norms, np.inf)


def robust_sigma(residuals: NDArray[np.float64]) -> float:
    """Normalised median absolute deviation: the noise level, unmoved by outliers."""
    return float(1.4826 * np.median(np.abs(residuals - np.median(residuals))))


def _cauchy_weights(residuals: NDArray[np.float64], c: float) -> NDArray[np.float64]:
    return 1.0 / (1.0 + (residuals / c) ** 2)


def _cauchy_cost(residuals: NDArray[np.float64], c: float) -> float:
    return float(0.5 * c * c * np.sum(np.log1p((residuals / c) ** 2)))


def map_size(A: NDArray[np.float64]) -> float:
    """|det A|^(1/3) of a (3, 3) map: its output units per count (a sphere fit's 1 / radius),
    the geometric mean of its gains."""
    return float(np.cbrt(abs(np.linalg.det(A))))


def _log_size(A: NDArray[np.float64]) -> float:
    """log |det A|^(1/3), the map's size; -inf where A is singular."""
    sign, log_det = np.linalg.slogdet(A)
    return log_det / 3 if sign > 0 else -np.inf


def sized_cost(cost: float, size: float) -> float:
    """A loss divided by |det A|^(2/3), from its `_log_size`: infinite for a singular or flipped
    A, or one so small the division overflows. A map collapsing to a point through samples
    that all lie on it costs 0 before the division, and 0 * inf had made it NaN (said as a
    RuntimeWarning on a replay of a crashed capture's one-sided tumble)."""
    if not np.isfinite(size):
        return np.inf
    with np.errstate(over="ignore"):
        return float(cost * np.exp(-2 * size))


def _log_size_gradient(A: NDArray[np.float64], model: str) -> NDArray[np.float64]:
    """d log |det A|^(1/3) / d(parameters): (1/3) tr(A^-1 dA) for each packed parameter."""
    inverse = np.linalg.inv(A)
    if model == "ellipsoid":  # an off-diagonal parameter sets two entries of A
        head = (2 - np.eye(3))[np.triu_indices(3)] * inverse[np.triu_indices(3)] / 3
    elif model == "diag":
        head = np.diag(inverse) / 3
    else:
        head = np.array([np.trace(inverse) / 3])
    return np.concatenate([head, np.zeros(3)])


def _levenberg_marquardt(
    x: NDArray[np.float64],
    p: NDArray[np.float64],
    model: str,
    c: float | None,
    max_iterations: int,
    tolerance: float,
    root_weights: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], int, bool]:
    """IRLS Levenberg-Marquardt on the radial residual; Cauchy loss of scale c, or plain if None.

    `root_weights` (n,) scale each sample's residual (the square roots of its weight); the
    Cauchy scale c is then in weighted units.

    The loss is divided by |det A|^(2/3), as if the residual were in raw units: the plain
    radial residual also falls to zero as A -> 0 with |b| = 1 (a huge sphere through a patch of
    samples), and noisy samples slide there. The division leaves the best shape and centre as
    they were and sets the size from the mean raw radius instead of the RMS: on noisy samples
    that halves the size's bias (the noise makes every |raw - centre| longer on average).
    """
    damping = 1e-3

    def evaluate(
        trial: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float]:
        A, b = unpack(trial, model)
        size = _log_size(A)
        r, u = radial_residuals(x, A, b)
        if root_weights is not None:
            r *= root_weights
        cost = _cauchy_cost(r, c) if c else 0.5 * float(r @ r)
        return r, u, sized_cost(cost, size), size

    r, u, cost, size = evaluate(p)
    if not np.isfinite(size):  # a singular or flipped start: nothing to refine
        return p, 0, False
    J: NDArray[np.float64] | None = None
    for iteration in range(1, max_iterations + 1):
        J = _jacobian(x, u, model, out=J)
        if root_weights is not None:
            J *= root_weights
        # the Jacobian of r / size is J - g r^T; its products are formed from J's, never it
        g = _log_size_gradient(unpack(p, model)[0], model)
        w = _cauchy_weights(r, c) if c else None
        Jw = J * w if w is not None else J
        a = Jw @ r
        s = float((r * w) @ r) if w is not None else float(r @ r)
        H = Jw @ J.T - np.outer(a, g) - np.outer(g, a) + s * np.outer(g, g)
        gradient = a - s * g
        scale = np.exp(-2 * size)  # H and gradient of the sized loss, times size^2
        while True:
            step = -np.linalg.solve(H + damping * np.diag(np.diag(H)), gradient)
            predicted = scale * (-float(gradient @ step) - 0.5 * float(step @ H @ step))
            if predicted <= tolerance * max(cost, 1e-300):
                return p, iteration, True  # the model promises no gain: at the minimum
            trial = p + step
            r_trial, u_trial, trial_cost, trial_size = evaluate(trial)
            if trial_cost <= cost:
                break
            damping *= 10
            if damping > 1e8:
                return p, iteration, True  # no step lowers the cost: at the minimum
        converged = abs(cost - trial_cost) <= tolerance * max(cost, 1e-300) or np.max(
            np.abs(step)
        ) < tolerance * max(1.0, float(np.max(np.abs(p))))
        p, r, u, cost, size = trial, r_trial, u_trial, trial_cost, trial_size
        damping = max(damping / 10, 1e-9)
        if converged:
            return p, iteration, True
    return p, max_iterations, False


def geometric_fit(
    raw: NDArray[np.float64],
    start: UnitSphereMap,
    model: str = "ellipsoid",
    robust: bool = True,
    max_iterations: int = 50,
    tolerance: float = 1e-10,
    seed: int = 0,
    weights: NDArray[np.float64] | None = None,
) -> UnitSphereMap:
    """Refine `start` by minimising the radial residual `|A raw + b| - 1` [2], its loss sized by
    |det A|^(2/3) (see `_levenberg_marquardt`).

    With `robust`, a Cauchy loss [3] of scale 1.5 x the residuals' MAD sigma keeps magnetic
    disturbances and glitches from pulling the fit; then samples beyond 4 sigma are dropped and
    plain least squares settles on the rest [4]. Long recordings converge on a random subset of
    GEOMETRIC_SUBSET samples first, then polish on every (kept) sample.

    Parameters
    ----------
    raw : (n, 3) float array, counts
    start : a map near the answer (a sphere or direct fit)
    model : "ellipsoid" (9 parameters), "diag" (6) or "sphere" (4)
    weights : (n,) each sample's weight, the inverse of its residual's variance (see
        `stillness.motion_weights`); the robust scale and the rejection are then of the
        weighted residuals
    """
    centre0, scale = normalisation(raw)
    root_weights = None if weights is None else np.sqrt(weights / np.max(weights))
    x = np.ascontiguousarray(((raw - centre0) / scale).T)  # (3, n): samples as columns
    start_sym = symmetric_form(start.A, start.b)
    A0 = start_sym.A * scale  # the start map in normalised coordinates
    b0 = start_sym.b + start_sym.A @ centre0
    p = pack(A0, b0, model)
    if model != "ellipsoid":  # project the start onto the smaller model's best sphere scale
        A_start, b_start = unpack(p, model)
        r, _ = radial_residuals(x, A_start, b_start)
        p[:-3] /= 1.0 + float(np.mean(r))
    subset, subset_weights = x, root_weights
    if x.shape[1] > GEOMETRIC_SUBSET:
        chosen = np.random.default_rng(seed).choice(x.shape[1], GEOMETRIC_SUBSET, replace=False)
        subset = np.ascontiguousarray(x[:, chosen])
        subset_weights = None if root_weights is None else root_weights[chosen]

    def weighted_residuals(
        columns: NDArray[np.float64], w: NDArray[np.float64] | None
    ) -> NDArray[np.float64]:
        r = radial_residuals(columns, *unpack(p, model))[0]
        return r if w is None else r * w

    c = None
    if robust:
        c = CAUCHY_TUNING * max(robust_sigma(weighted_residuals(subset, subset_weights)), 1e-6)
    p, iterations, converged = _levenberg_marquardt(
        subset, p, model, c, max_iterations, tolerance, subset_weights
    )
    if robust:  # re-estimate the scale from the refined residuals and settle again
        c = CAUCHY_TUNING * max(robust_sigma(weighted_residuals(subset, subset_weights)), 1e-6)
        p, more, converged = _levenberg_marquardt(
            subset, p, model, c, max_iterations, tolerance, subset_weights
        )
        iterations += more
    outliers = 0
    polish = max(tolerance, POLISH_TOLERANCE)
    if robust and c is not None:
        # k-sigma rejection [4]: plain least squares on the samples within 4 sigma, so clean data
        # gets the efficient fit and disturbed samples get no say at all
        inliers = np.abs(weighted_residuals(x, root_weights)) <= REJECT_SIGMA * c / CAUCHY_TUNING
        outliers = int(np.sum(~inliers))
        p, more, converged = _levenberg_marquardt(
            np.ascontiguousarray(x[:, inliers]),
            p,
            model,
            None,
            10,
            polish,
            None if root_weights is None else root_weights[inliers],
        )
        iterations += more
    elif subset is not x:
        p, more, converged = _levenberg_marquardt(x, p, model, None, 10, polish, root_weights)
        iterations += more
    A, b = unpack(p, model)
    A_raw, b_raw = from_normalised(A, b, centre0, scale)
    return UnitSphereMap(
        A=A_raw,
        b=b_raw,
        iterations=iterations,
        converged=converged,
        robust_scale=None if c is None else c,
        outliers=outliers,
    )


def _covariance(
    raw: NDArray[np.float64],
    sym: UnitSphereMap,
    model: str,
    radial_sigma: NDArray[np.float64] | None = None,
    weights: NDArray[np.float64] | None = None,
) -> NDArray[np.float64] | None:
    """The covariance of `model`'s parameters (see `parameter_std_errors`), or None; with
    `weights` (n,), each sample's inverse variance relative to the others', of the weighted fit."""
    columns = np.ascontiguousarray(raw.T)
    r, u = radial_residuals(columns, sym.A, sym.b)
    J = _jacobian(columns, u, model)
    n_params = J.shape[0]
    if len(r) <= n_params:
        return None
    if radial_sigma is None:
        w = np.ones(len(r)) if weights is None else weights
        information = (J * w) @ J.T / (float(w @ r**2) / (len(r) - n_params))
    else:
        weighted = J / np.asarray(radial_sigma, dtype=np.float64)
        information = weighted @ weighted.T
    try:
        return np.asarray(np.linalg.inv(information))
    except np.linalg.LinAlgError:
        return None


def parameter_std_errors(
    raw: NDArray[np.float64],
    A: NDArray[np.float64],
    b: NDArray[np.float64],
    model: str,
    radial_sigma: NDArray[np.float64] | None = None,
) -> dict[str, list[float]] | None:
    """Standard errors `sqrt(diag(s^2 (J^T J)^-1))` of the symmetric A and b, in raw units.

    A and b map onto the unit sphere; the errors are of that map (multiply by the reference
    magnitude for output units). s^2 is the residuals' variance; where `radial_sigma` (n,), the
    known noise of each sample's radial residual, is given instead, the errors are
    `sqrt(diag((J^T Sigma^-1 J)^-1))`: at the true A and b, the Cramer-Rao bound, the smallest
    spread an unbiased fit of these samples can have. None when J^T J is singular.
    """
    covariance = _covariance(raw, symmetric_form(A, b), model, radial_sigma)
    if covariance is None:
        return None
    errors = np.sqrt(np.clip(np.diag(covariance), 0, None))
    if model == "ellipsoid":
        A_err = np.zeros((3, 3))
        A_err[np.triu_indices(3)] = errors[:6]
        A_err = A_err + np.triu(A_err, 1).T
    elif model == "diag":
        A_err = np.diag(errors[:3])
    else:
        A_err = errors[0] * np.eye(3)
    return {"A": A_err.tolist(), "b": errors[-3:].tolist()}


def fibonacci_sphere(n: int) -> NDArray[np.float64]:
    """n unit vectors (n, 3) spread evenly over the sphere."""
    index = np.arange(n) + 0.5
    z = 1 - 2 * index / n
    angle = np.pi * (1 + 5**0.5) * index
    r = np.sqrt(1 - z * z)
    return np.column_stack([r * np.cos(angle), r * np.sin(angle), z])


SPHERE_DIRECTIONS = 500  # an RMS over the sphere to 1e-4 of what 50,000 directions give


def norm_change(
    first: UnitSphereMap, second: UnitSphereMap, magnitude: float = 1.0, directions: int = 2000
) -> NDArray[np.float64]:
    """`|y2| / |y1| - 1` (directions,) at the raw values that `first` maps onto evenly spread
    directions of `magnitude`: how differently the two maps correct the same field."""
    corrected = magnitude * fibonacci_sphere(directions)
    raw = np.linalg.solve(first.A, (corrected - first.b).T)
    other = second.A @ raw + second.b[:, None]
    return np.asarray(np.linalg.norm(other, axis=0) / magnitude - 1)


def correction_std_error(
    raw: NDArray[np.float64],
    fit: UnitSphereMap,
    model: str,
    weights: NDArray[np.float64] | None = None,
) -> float | None:
    """How closely `raw` (n, 3) fixes the corrected norm everywhere: the RMS over the whole
    sphere of the standard error of `|A m + b|`, at the raw m the map sends to each direction
    (the parameters' covariance carried to the norm). Where the samples cover part of the
    sphere, it is large in the directions they never reached. `weights` (n,) are those the fit
    had (see `geometric_fit`). None when J^T J is singular.
    """
    sym = symmetric_form(fit.A, fit.b)
    covariance = _covariance(raw, sym, model, weights=weights)
    if covariance is None:
        return None
    u = np.ascontiguousarray(fibonacci_sphere(SPHERE_DIRECTIONS).T)
    m = np.asarray(np.linalg.solve(sym.A, u - sym.b[:, None]), dtype=np.float64)
    J = _jacobian(m, u, model)
    return float(np.sqrt(np.mean(np.einsum("ij,ij->j", J, covariance @ J))))
