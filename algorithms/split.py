"""Reproducible training and validation sets.

Neighbouring samples of a recording are correlated, so the default split is by time: the
recording is cut into blocks and whole blocks go to validation.
"""

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.errors import CalibrationError


@dataclass(frozen=True)
class Split:
    """Indices of the two sets and how they were chosen (recorded with every fit)."""

    train: NDArray[np.intp]
    validation: NDArray[np.intp]
    mode: str
    holdout: float
    seed: int
    blocks: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "holdout": self.holdout,
            "seed": self.seed,
            "blocks": self.blocks,
            "train_samples": len(self.train),
            "validation_samples": len(self.validation),
        }


def split_samples(
    n: int, holdout: float = 0.3, mode: str = "time", seed: int = 0, blocks: int = 10
) -> Split:
    """Split n samples: `mode` "time" sends whole blocks, "random" single samples, to validation.

    A `holdout` of 0 keeps every sample for training.

    With "time", the validation blocks are a seeded random choice of round(holdout * blocks) of
    the `blocks` equal blocks, so neither set is only the start or the end of a recording.
    """
    if not 0 <= holdout < 1:
        raise CalibrationError(f"holdout must be from 0 up to 1, got {holdout}: use e.g. 0.3")
    rng = np.random.default_rng(seed)
    index = np.arange(n)
    if holdout == 0:  # fit on everything, as Magneto and magcal do; no validation numbers
        in_validation = np.zeros(n, dtype=bool)
    elif mode == "random":
        in_validation = np.zeros(n, dtype=bool)
        in_validation[rng.choice(n, max(1, round(holdout * n)), replace=False)] = True
    elif mode == "time":
        block_of = index * blocks // max(n, 1)
        held = max(1, round(holdout * blocks))
        if held >= blocks:
            raise CalibrationError(
                f"holdout {holdout} sends all {blocks} time blocks to validation, leaving none "
                "to train on: use e.g. 0.3"
            )
        chosen = rng.choice(blocks, held, replace=False)
        in_validation = np.isin(block_of, chosen)
    else:
        raise CalibrationError(f"unknown split mode {mode!r}: use 'time' or 'random'")
    return Split(
        train=index[~in_validation],
        validation=index[in_validation],
        mode=mode,
        holdout=holdout,
        seed=seed,
        blocks=blocks,
    )


REPEATED_CHECKED = 2000  # validation rows looked up: the share is then known to about 1%


def repeated_share(
    train: NDArray[np.float64], validation: NDArray[np.float64], seed: int = 0
) -> float:
    """The share of `validation` rows (m, k) that repeat a `train` row (n, k) exactly, from
    REPEATED_CHECKED of them at most: about 1 where one recording was given as both.

    Two tumbles recorded apart share a row only where every axis reads the same count again,
    which noise makes rare."""
    if not len(train) or not len(validation):
        return 0.0
    rng = np.random.default_rng(seed)
    if len(validation) > REPEATED_CHECKED:
        validation = validation[rng.choice(len(validation), REPEATED_CHECKED, replace=False)]
    # the rows whose weighted sum a validation row shares, then the rows themselves compared
    weights = rng.uniform(1.0, 2.0, size=train.shape[1])
    candidates = train[np.isin(train @ weights, validation @ weights)]
    return float(np.isin(_row_keys(validation), _row_keys(candidates)).mean())


def _row_keys(rows: NDArray[np.float64]) -> NDArray[np.void]:
    """Each row as one opaque value, equal where the rows are (+0.0 stands for -0.0)."""
    rows = np.ascontiguousarray(rows, dtype=np.float64) + 0.0
    return rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()
