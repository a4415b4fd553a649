"""Results that explain themselves: the model, units, algorithm and numbers of a fit.

Every calibration in tumblecal has one model form, `corrected = A @ raw + b`, with raw values in
the sensor's counts and corrected values in physical units.
"""

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

MODEL = "corrected = A @ raw + b"
# 2: the loss is divided by |det A|^(2/3); 3: the accelerometer weighs in moving samples and
# asks for one hold per unknown; 4: a tumble under half the sphere, or still in fewer than 18
# places, keeps the model it expects to correct best over the whole sphere; 5: an
# accelerometer's drift is read on its still samples alone, and a separate validation recording
# is checked for repeating the training one; 6: a gyro-scale recording of several turns is cut
# into them at the rests between, and a tumble validates on its still samples from 18 of them;
# 7: a gyro-scale turn still turning when its recording ends is left out, never a scale, and
# of turns about one axis the last gives its scale; 8: the Allan numbers are read off taus of 9
# clusters or more, and a bias instability whose curve still falls there is an upper bound
ALGORITHMS_VERSION = "8"


@dataclass(frozen=True)
class Algorithm:
    """Which method made a result, its version and the options it ran with."""

    name: str
    options: Mapping[str, Any] = field(default_factory=dict)
    version: str = ALGORITHMS_VERSION

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "version": self.version, "options": dict(self.options)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Self:
        return cls(data["name"], dict(data.get("options", {})), str(data["version"]))


@dataclass(frozen=True, eq=False)
class Calibration:
    """One sensor's correction `corrected = A @ raw + b` and what is known about its quality.

    A : (d, d) float array, unit per count; b : (d,) float array, unit.
    `metrics` holds one mapping per sample set ("train", "validation") and "fit" for the fit
    itself; `details` holds what a step adds (the ellipse's x0, y0, a, b; a gyro's drift rate);
    `rows` names the input rows of each sample set, for per-sample residuals.
    """

    sensor: str
    A: NDArray[np.float64]
    b: NDArray[np.float64]
    raw_unit: str
    unit: str
    reference_magnitude: float | None
    algorithm: Algorithm
    metrics: Mapping[str, Any] = field(default_factory=dict)
    coverage: Mapping[str, Any] = field(default_factory=dict)
    split: Mapping[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    details: Mapping[str, Any] = field(default_factory=dict)
    rows: Mapping[str, NDArray[np.intp]] = field(default_factory=dict)  # not saved in to_dict

    def apply(self, raw: ArrayLike) -> NDArray[np.float64]:
        """Correct raw samples: (n, d) counts -> (n, d) in `unit`."""
        return np.asarray(raw, dtype=np.float64) @ self.A.T + self.b

    def to_dict(self) -> dict[str, Any]:
        """The fit contract's sensor object, ready for JSON."""
        return jsonable(
            {
                "sensor": self.sensor,
                "model": MODEL,
                "A": self.A,
                "b": self.b,
                "raw_unit": self.raw_unit,
                "unit": self.unit,
                "reference_magnitude": self.reference_magnitude,
                "algorithm": self.algorithm.to_dict(),
                "metrics": self.metrics,
                "coverage": self.coverage,
                "split": self.split,
                "warnings": list(self.warnings),
                "details": self.details,
            }
        )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Self:
        """The inverse of `to_dict` (a saved fit keeps no `rows`)."""
        return cls(
            sensor=data["sensor"],
            A=np.array(data["A"], dtype=np.float64),
            b=np.array(data["b"], dtype=np.float64),
            raw_unit=data["raw_unit"],
            unit=data["unit"],
            reference_magnitude=data.get("reference_magnitude"),
            algorithm=Algorithm.from_dict(data["algorithm"]),
            metrics=data.get("metrics", {}),
            coverage=data.get("coverage", {}),
            split=data.get("split", {}),
            warnings=tuple(data.get("warnings", ())),
            details=data.get("details", {}),
        )


def jsonable(value: Any) -> Any:
    """Arrays and numpy scalars as lists and Python numbers; NaN and infinity as None."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.bool_ | bool):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        number = float(value)
        return number if np.isfinite(number) else None
    return value
