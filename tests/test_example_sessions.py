"""The example sessions shipped in sessions/: readable, intact, and replaying to what they hold."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tumblecal.algorithms.replay import replay_session
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.names import find_sessions

# only the tracked examples: sessions a user records land beside them
EXAMPLES = sorted(
    path
    for path in find_sessions(Path(__file__).resolve().parents[1] / "sessions")
    if "-example-" in path.name
)


def test_there_are_examples_of_each_kind() -> None:
    names = [path.name for path in EXAMPLES]
    assert len(names) >= 2
    assert any(name.endswith("-example-interrupted") for name in names)


@pytest.mark.parametrize(
    "path", [p for p in EXAMPLES if (p / "calibration.json").exists()], ids=lambda p: p.name
)
def test_complete_examples_replay_to_their_calibration(path: Path, tmp_path) -> None:
    copy = tmp_path / path.name
    shutil.copytree(path, copy)
    session = Session.open(copy)
    assert session.verify() == ([], [])
    stored = json.loads((path / "calibration.json").read_text())
    replayed = replay_session(session).calibration
    assert replayed["revision"] == f"{int(stored['revision']) + 1:04d}"
    for sensor, values in stored["sensors"].items():
        np.testing.assert_allclose(replayed["sensors"][sensor]["A"], values["A"], rtol=1e-6)
        np.testing.assert_allclose(replayed["sensors"][sensor]["b"], values["b"], rtol=1e-6)
    truth = json.loads((path / "truth.json").read_text())["sensors"]
    for sensor in ("accel", "mag"):
        A, A_true = np.array(values_of(replayed, sensor)), np.array(truth[sensor]["A"])
        metric = A_true.T @ A_true  # up to a rotation
        np.testing.assert_allclose(A.T @ A, metric, atol=0.05 * np.max(metric))


def values_of(calibration: dict, sensor: str) -> list:
    return calibration["sensors"][sensor]["A"]


def test_the_interrupted_example_opens_with_every_whole_row() -> None:
    (path,) = [p for p in EXAMPLES if p.name.endswith("-example-interrupted")]
    session = Session.open(path)
    assert session.steps["tumble"]["status"] == "incomplete"
    table = session.read_raw("tumble")
    assert len(table.data) == 900
    assert "cut short" in table.notes[0]
