"""Ellipsoid fits: exact on ideal data, the ILS's split matches the 3N x 12 system it replaces."""

import numpy as np
import pytest

from tumblecal.algorithms.ellipsoid import (
    UnitSphereMap,
    correction_std_error,
    fibonacci_sphere,
    geometric_fit,
    li_griffiths,
    norm_change,
    parameter_std_errors,
    sized_cost,
    sphere_fit,
    symmetric_form,
)
from tumblecal.algorithms.errors import DegenerateDataError
from tumblecal.algorithms.ils import ils_step, iterated_least_squares


def sphere_points(n: int, seed: int) -> np.ndarray:
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def distorted(seed: int = 0, n: int = 500) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Raw samples of an exactly known ellipsoid: raw = D h + c, h on the unit sphere."""
    rng = np.random.default_rng(seed)
    D = np.diag([900.0, 1100.0, 1000.0]) + 40 * rng.normal(size=(3, 3))
    c = np.array([120.0, -80.0, 35.0])
    return sphere_points(n, seed) @ D.T + c, D, c


def corrected_norms(fit, raw: np.ndarray) -> np.ndarray:
    return np.linalg.norm(raw @ fit.A.T + fit.b, axis=1)


@pytest.mark.parametrize("fit", [li_griffiths, lambda raw: geometric_fit(raw, sphere_fit(raw))])
def test_ideal_ellipsoid_is_recovered_exactly(fit) -> None:
    raw, D, c = distorted()
    result = fit(raw)
    np.testing.assert_allclose(corrected_norms(result, raw), 1.0, atol=1e-8)
    # same correction up to a rotation: A^T A equals inv(D D^T) when A inverts D
    np.testing.assert_allclose(result.A.T @ result.A, np.linalg.inv(D @ D.T), rtol=1e-6)
    np.testing.assert_allclose(-np.linalg.solve(result.A, result.b), c, atol=1e-6)
    np.testing.assert_allclose(result.A, result.A.T)


def test_ils_converges_to_the_ideal_ellipsoid() -> None:
    raw, _D, _ = distorted()
    solution = iterated_least_squares(raw, max_iterations=200)
    assert solution.converged
    np.testing.assert_allclose(corrected_norms(solution, raw), 1.0, atol=1e-6)


def test_ils_step_equals_the_direct_3n_by_12_system() -> None:
    raw, _, _ = distorted(n=200)
    x = raw / 1000
    M, c = ils_step(x)
    n = len(x)
    design = np.zeros((3 * n, 12))
    for axis in range(3):  # row block `axis` holds [x y z 1] in that axis's four unknowns
        design[axis::3, 4 * axis : 4 * axis + 3] = x
        design[axis::3, 4 * axis + 3] = 1
    targets = (x / np.linalg.norm(x, axis=1, keepdims=True)).reshape(-1)
    unknowns, *_ = np.linalg.lstsq(design, targets, rcond=None)
    np.testing.assert_allclose(M, unknowns.reshape(3, 4)[:, :3], atol=1e-10)
    np.testing.assert_allclose(c, unknowns.reshape(3, 4)[:, 3], atol=1e-10)


def test_robust_fit_ignores_disturbed_samples() -> None:
    raw, _D, _ = distorted(n=2000)
    rng = np.random.default_rng(3)
    noisy = raw + rng.normal(scale=5.0, size=raw.shape)
    hit = rng.random(len(raw)) < 0.1
    disturbed = noisy.copy()
    disturbed[hit] += rng.uniform(300, 900, size=(hit.sum(), 1)) * sphere_points(hit.sum(), 9)
    clean_fit = geometric_fit(noisy, li_griffiths(noisy))
    robust = geometric_fit(disturbed, li_griffiths(disturbed))
    plain = geometric_fit(disturbed, li_griffiths(disturbed), robust=False)
    error = {
        name: np.sqrt(np.mean((corrected_norms(f, raw) - 1) ** 2))
        for name, f in {"clean": clean_fit, "robust": robust, "plain": plain}.items()
    }
    assert error["robust"] < 2 * error["clean"] + 1e-3
    assert error["plain"] > 3 * error["robust"]
    assert robust.outliers >= 0.05 * len(raw)


def test_weights_of_one_change_nothing_and_weights_near_zero_silence_samples() -> None:
    raw, _D, _ = distorted(n=2000)
    noisy = raw + np.random.default_rng(4).normal(scale=5.0, size=raw.shape)
    plain = geometric_fit(noisy, sphere_fit(noisy), robust=False)
    ones = geometric_fit(noisy, sphere_fit(noisy), robust=False, weights=np.ones(len(raw)))
    np.testing.assert_allclose(ones.A, plain.A, rtol=1e-9)
    np.testing.assert_allclose(ones.b, plain.b, rtol=1e-9, atol=1e-12)
    # a third of the samples 30% too long, all but silenced: the fit is the clean two thirds'
    bad = np.arange(len(raw)) % 3 == 0
    stretched = noisy.copy()
    stretched[bad] = 1.3 * (noisy[bad] - noisy.mean(axis=0)) + noisy.mean(axis=0)
    weights = np.where(bad, 1e-12, 1.0)
    weighted = geometric_fit(stretched, sphere_fit(noisy), robust=False, weights=weights)
    clean = geometric_fit(noisy[~bad], sphere_fit(noisy), robust=False)
    np.testing.assert_allclose(weighted.A, clean.A, rtol=1e-5)
    unweighted = geometric_fit(stretched, sphere_fit(noisy), robust=False)
    assert not np.allclose(unweighted.A, clean.A, rtol=1e-2)


def noisy_hemisphere(noise: float, n: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """Samples on the upper half of a sphere of radius 500 about a known centre, with radial
    noise of `noise` x the radius (a badly disturbed magnetometer)."""
    rng = np.random.default_rng(0)
    up = sphere_points(2 * n, 0)
    up = up[up[:, 2] > 0][:n]
    centre = np.array([200.0, -100.0, 50.0])
    return up * (500 * (1 + noise * rng.normal(size=len(up))))[:, None] + centre, centre


@pytest.mark.parametrize("model", ["sphere", "diag", "ellipsoid"])
@pytest.mark.parametrize("robust", [True, False])
def test_noisy_samples_do_not_slide_to_a_huge_sphere(model: str, robust: bool) -> None:
    # |A raw + b| - 1 also vanishes as A -> 0 with |b| = 1; these samples used to slide there
    raw, centre = noisy_hemisphere(0.2)
    fit = geometric_fit(raw, sphere_fit(raw), model=model, robust=robust)
    radius = 1 / np.cbrt(np.linalg.det(fit.A))
    assert fit.converged
    assert 0.8 * 500 < radius < 1.2 * 500
    if model == "sphere":  # the model the samples were drawn from
        assert np.linalg.norm(-np.linalg.solve(fit.A, fit.b) - centre) < 0.05 * 500
        assert abs(radius / 500 - 1) < 0.02


@pytest.mark.parametrize("sigma", [0.05, 0.1])
def test_the_size_comes_from_the_mean_raw_radius(sigma: float) -> None:
    # noise of sigma per axis makes |raw - centre| longer by sigma^2 on average; the RMS-based
    # size of the plain radial residual would be 2 sigma^2 too long
    rng = np.random.default_rng(2)
    raw = 500 * sphere_points(100_000, 1) + 500 * sigma * rng.normal(size=(100_000, 3))
    fit = geometric_fit(raw, sphere_fit(raw), model="sphere", robust=False)
    excess = 1 / np.cbrt(np.linalg.det(fit.A)) / 500 - 1
    assert abs(excess - sigma**2) < 0.3 * sigma**2


def test_symmetric_form_keeps_every_norm() -> None:
    raw, _, _ = distorted()
    A = np.random.default_rng(1).normal(size=(3, 3)) / 1000
    b = np.array([0.1, 0.2, -0.3])
    sym = symmetric_form(A, b)
    np.testing.assert_allclose(
        np.linalg.norm(raw @ sym.A.T + sym.b, axis=1), np.linalg.norm(raw @ A.T + b, axis=1)
    )
    np.testing.assert_allclose(sym.A, sym.A.T, atol=1e-15)


def test_standard_errors_shrink_with_more_samples() -> None:
    errors = []
    for n in (500, 8000):
        raw, _, _ = distorted(n=n)
        raw = raw + np.random.default_rng(n).normal(scale=5.0, size=raw.shape)
        fit = geometric_fit(raw, li_griffiths(raw))
        errors.append(np.array(parameter_std_errors(raw, fit.A, fit.b, "ellipsoid")["b"]))
    ratio = errors[0] / errors[1]
    np.testing.assert_allclose(ratio, 4.0, rtol=0.3)  # sqrt(8000 / 500)


def test_bound_of_known_noise_is_the_hand_computed_one() -> None:
    # 14 unit directions (6 axes, 8 cube corners) under A = I, b = 0, radial noise sigma: the
    # odd moments vanish, so b is apart from A, with information 14/3 I / sigma^2; the diagonal
    # of A has information (2 I + 8/9 ones) / sigma^2, each off-diagonal 32/9 / sigma^2
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) / 3**0.5
    u = np.vstack([np.eye(3), -np.eye(3), corners])
    sigma = 0.02
    bound = parameter_std_errors(u, np.eye(3), np.zeros(3), "ellipsoid", np.full(14, sigma))
    A_err = np.array(bound["A"])
    np.testing.assert_allclose(np.diag(A_err), sigma * (17 / 42) ** 0.5, rtol=1e-12)
    np.testing.assert_allclose(A_err[np.triu_indices(3, 1)], sigma * (9 / 32) ** 0.5, rtol=1e-12)
    np.testing.assert_allclose(bound["b"], sigma * (3 / 14) ** 0.5, rtol=1e-12)
    # the sphere's size a and centre: 1 / sqrt(N) and sqrt(3 / N) of sigma
    sphere = parameter_std_errors(u, np.eye(3), np.zeros(3), "sphere", np.full(14, sigma))
    np.testing.assert_allclose(sphere["A"][0][0], sigma / 14**0.5, rtol=1e-12)
    np.testing.assert_allclose(sphere["b"], sigma * (3 / 14) ** 0.5, rtol=1e-12)


def test_planar_samples_are_refused_by_the_direct_fit() -> None:
    circle = sphere_points(300, 0)
    circle[:, 2] = 0
    with pytest.raises(DegenerateDataError):
        li_griffiths(circle * 1000)


def test_a_singular_start_is_not_refined_and_says_so() -> None:
    raw, _, _ = distorted()
    flat = UnitSphereMap(A=np.diag([1e-3, 1e-3, 0.0]), b=np.zeros(3))
    fit = geometric_fit(raw, flat, model="ellipsoid", robust=False)
    assert not fit.converged


def predicted_and_seen_correction_error(model: str, weighted: bool) -> tuple[float, float]:
    """A hemisphere of 400 samples at 1% noise (weighted: 5% within 30 degrees of the rim,
    weighted as such), refitted 60 times: the RMS predicted standard error of the corrected
    norm over the whole sphere, unvisited half included, and the spread the fits show there."""
    D = np.diag([1.0, 1.1, 0.9])
    truth_raw = sphere_points(2000, 99) @ D.T  # where the true field's directions land raw
    rng = np.random.default_rng(5)
    predicted, seen = [], []
    for _ in range(60):
        h = sphere_points(400, int(rng.integers(1 << 30)))
        h[:, 2] = np.abs(h[:, 2])
        sigma = np.where(weighted & (h[:, 2] < 0.5), 0.05, 0.01)
        weights = (0.01 / sigma) ** 2 if weighted else None
        raw = (h + sigma[:, None] * rng.normal(size=h.shape)) @ D.T
        fit = geometric_fit(raw, sphere_fit(raw), model=model, robust=False, weights=weights)
        predicted.append(correction_std_error(raw, fit, model, weights))
        seen.append(np.linalg.norm(truth_raw @ fit.A.T + fit.b, axis=1) - 1)
    return np.sqrt(np.mean(np.square(predicted))), np.sqrt(np.mean(np.concatenate(seen) ** 2))


@pytest.mark.parametrize("weighted", [False, True])
@pytest.mark.parametrize("model", ["ellipsoid", "diag"])
def test_the_correction_error_over_the_sphere_is_what_repeated_fits_show(
    model: str, weighted: bool
) -> None:
    # measured 1.00 and 0.98 unweighted, 0.98 and 0.96 weighted (1.26 had the weights been
    # left out of the prediction)
    predicted, spread = predicted_and_seen_correction_error(model, weighted)
    assert 0.85 < predicted / spread < 1.15


def test_norm_change_is_the_hand_computed_one() -> None:
    unit = UnitSphereMap(np.eye(3), np.zeros(3))
    assert np.allclose(norm_change(unit, UnitSphereMap(1.02 * np.eye(3), np.zeros(3))), 0.02)
    # a centre moved by 0.1: |u + 0.1 z| - 1 at every direction u
    shift = norm_change(unit, UnitSphereMap(np.eye(3), np.array([0, 0, 0.1])), directions=4)
    u = fibonacci_sphere(4)
    assert np.allclose(shift, np.linalg.norm(u + np.array([0, 0, 0.1]), axis=1) - 1)


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_the_sized_loss_of_a_collapsed_or_vanishing_map_is_infinite_without_a_warning() -> None:
    assert sized_cost(2.0, 0.5) == pytest.approx(2.0 * np.exp(-1.0))
    assert sized_cost(0.0, -np.inf) == np.inf  # a point through samples all on it: was NaN
    assert sized_cost(1.0, -np.inf) == np.inf  # singular or flipped
    assert sized_cost(1.0, -400.0) == np.inf  # |det A|^(2/3) under the smallest float
    assert sized_cost(0.0, -3.0) == 0.0
