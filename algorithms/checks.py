"""Validation at the edge of the math: shapes, finiteness and sample counts."""

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tumblecal.algorithms.errors import BadSamplesError, TooFewSamplesError

# counts are 16 bits, and no unit a user gives brings a reading near this; far beyond it the
# squares a fit takes overflow
MAX_READING = 1e12


def as_samples(samples: ArrayLike, name: str, columns: int = 3) -> NDArray[np.float64]:
    """Return `samples` as an (n, columns) float64 array, or raise naming the quantity.

    Parameters
    ----------
    samples : (n, columns) array-like
    name : what the samples are, for the message ("magnetometer samples")
    columns : how many values each sample has
    """
    array = np.asarray(samples, dtype=np.float64)
    if columns == 1 and array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2 or array.shape[1] != columns:
        raise BadSamplesError(
            f"{name} must have {columns} column{'s' if columns > 1 else ''} per sample, "
            f"got an array of shape {array.shape}: check the column selection"
        )
    bad = ~np.isfinite(array).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise BadSamplesError(
            f"{name}: {int(bad.sum())} sample(s) hold NaN or infinite values "
            f"(first at row {first}): "
            "remove or repair those rows"
        )
    huge = (np.abs(array) > MAX_READING).any(axis=1)
    if huge.any():
        raise BadSamplesError(
            f"{name}: {int(huge.sum())} sample(s) hold values beyond {MAX_READING:g} "
            f"(first at row {int(np.flatnonzero(huge)[0])}), which no sensor reads: check the "
            "columns (a time stamp, say) and the units"
        )
    return array


def require_samples(n: int, needed: int, name: str, model: str) -> None:
    """Raise TooFewSamplesError unless there are at least `needed` samples."""
    if n < needed:
        raise TooFewSamplesError(
            f"only {n} {name}; the {model} needs at least {needed}: record more samples"
        )
