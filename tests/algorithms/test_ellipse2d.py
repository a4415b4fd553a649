import numpy as np
import pytest

from tumblecal.algorithms.ellipse2d import fit_ellipse_iterated, fit_ellipse_lab
from tumblecal.algorithms.errors import DegenerateDataError, TooFewSamplesError
from tumblecal.algorithms.tables import read_table


def ellipse(x0: float, y0: float, a: float, b: float, radius: float, n: int = 60) -> np.ndarray:
    angle = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([x0 + a * radius * np.cos(angle), y0 + b * radius * np.sin(angle)])


def test_lab_fit_is_exact_on_an_ideal_ellipse() -> None:
    fit = fit_ellipse_lab(ellipse(0.4, -0.3, 1.1, 2.1, radius=1.5), radius=1.5)
    assert fit.details == pytest.approx({"x0": 0.4, "y0": -0.3, "a": 1.1, "b": 2.1}, abs=1e-9)
    corrected = fit.apply(ellipse(0.4, -0.3, 1.1, 2.1, radius=1.5))
    np.testing.assert_allclose(np.linalg.norm(corrected, axis=1), 1.5, atol=1e-9)


def test_iterated_fit_handles_a_rotated_ellipse() -> None:
    rotation = np.array([[np.cos(0.5), -np.sin(0.5)], [np.sin(0.5), np.cos(0.5)]])
    points = ellipse(0, 0, 1.3, 0.7, 1.0, n=200) @ rotation.T + [2.0, -1.0]
    fit = fit_ellipse_iterated(points, max_iterations=50)
    np.testing.assert_allclose(np.linalg.norm(fit.apply(points), axis=1), 1.0, atol=1e-6)
    assert fit.metrics["fit"]["converged"]


def test_line_of_points_is_refused() -> None:
    with pytest.raises(DegenerateDataError):
        fit_ellipse_lab(np.column_stack([np.linspace(0, 1, 20), np.linspace(0, 1, 20) ** 2 * 0]))
    with pytest.raises(TooFewSamplesError):
        fit_ellipse_lab(ellipse(0, 0, 1, 1, 1, n=4))


def test_course_ellipse_corrects_to_the_unit_circle(real_data) -> None:
    xy = read_table(real_data / "ece167-bno055" / "ellipse_xy.csv").data
    fit = fit_ellipse_lab(xy)
    norms = np.linalg.norm(fit.apply(xy), axis=1)
    raw_norms = np.linalg.norm(xy, axis=1)
    assert abs(norms.mean() - 1) < 0.01
    assert np.std(norms) < 0.1 < np.std(raw_norms)
