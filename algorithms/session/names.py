"""What sessions, steps and raw columns are called, and where sessions are found."""

import re
from collections.abc import Iterator
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

from tumblecal.algorithms.session.errors import UnknownStepError, UnsafeSessionIdError

STEPS = (
    "ellipse2d",
    "six-position",
    "minmax",
    "gyro-bias",
    "gyro-drift",
    "gyro-scale",
    "tumble",
    "tumble-validation",
)
SIDE_CODES = ("+x", "-x", "+y", "-y", "+z", "-z")  # the six-position `side` column: 1..6, 0 moving


_LABEL = r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}"
_SESSION_ID = re.compile(r"\d{8}T\d{6}Z(-" + _LABEL + r")?")


def tool_version() -> str:
    try:
        return metadata.version("tumblecal")
    except metadata.PackageNotFoundError:
        return "unknown"


def utc_now() -> datetime:
    return datetime.now(UTC)


def iso_utc(moment: datetime) -> str:
    return moment.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def new_session_id(label: str = "", now: datetime | None = None) -> str:
    """`20261213T101500Z-label`: UTC time, then a label of safe characters."""
    stamp = (now or utc_now()).astimezone(UTC).strftime("%Y%m%dT%H%M%SZ")
    if label and not re.fullmatch(_LABEL, label):
        raise UnsafeSessionIdError(
            f"label {label!r} is not allowed: use up to 64 ASCII letters, digits, '.', '_' or '-', "
            "starting with a letter or digit"
        )
    return f"{stamp}-{label}" if label else stamp


def is_session_id(name: str) -> bool:
    return bool(_SESSION_ID.fullmatch(name))


def check_session_id(session_id: str) -> str:
    """Return the id if it is safe (UTC stamp plus optional label), else raise."""
    if not is_session_id(session_id):
        raise UnsafeSessionIdError(
            f"{session_id!r} is not a session id: ids look like 20261213T101500Z-label (letters, "
            "digits, '.', '_' and '-' only)"
        )
    return session_id


def check_step(step: str) -> str:
    if step not in STEPS:
        raise UnknownStepError(f"unknown step {step!r}: use one of {', '.join(STEPS)}")
    return step


def column_unit(column: str) -> str:
    """The unit of a raw column in the session layout, for the manifest."""
    if column == "t_s":
        return "s"
    if column in ("side", "turn", "axis"):
        return "index"
    if column[:1] in "amg" and column[1:] in ("x", "y", "z"):
        return "counts"
    return {"temp": "degC", "calib_stat": "bits"}.get(column, "input")


SENSOR_STEPS = STEPS[1:]  # what the calibration is made of; the 2D ellipse is simulated points
# the steps a recording may be added to once complete (a side missed, a gap in the coverage, a
# turn about an axis missed): their fits take holds, samples or whole turns, where a rest
# continued after a pause would be two rests
ADDABLE_STEPS = ("six-position", "minmax", "gyro-scale", "tumble", "tumble-validation")


def raw_recordings(path: Path) -> list[Path]:
    """The raw files in a session's folder, `raw/<step>.csv` (and any other CSV put there), by
    name: what a session holds even where its manifest is lost."""
    return sorted((path / "raw").glob("*.csv"))


def path_argument(path: Path) -> str:
    """`path` as a command's SESSION argument that names it as a path: with a `/` (./ID), as
    a bare name is looked for in the sessions folder instead."""
    text = str(path)
    return text if "/" in text else f"./{text}"


def is_label(text: str) -> bool:
    """Whether `text` can label a session (see `new_session_id`)."""
    return re.fullmatch(_LABEL, text) is not None


def labelled_sessions(sessions_dir: Path, label: str) -> list[Path]:
    """The sessions under `sessions_dir` labelled `label`, oldest first; none for a text that
    cannot be a label."""
    if not is_label(label):
        return []
    return [
        path
        for path in find_sessions(sessions_dir)
        if is_session_id(path.name) and path.name.endswith(f"Z-{label}")
    ]


def find_sessions(sessions_dir: Path) -> Iterator[Path]:
    """Session directories under `sessions_dir`, oldest first: those with a manifest, and those
    whose manifest is lost but whose recordings are not (see `recover`). One renamed to what is
    no id is listed too, for `Session.open` to say so: it sorts after the ids."""
    folder = Path(sessions_dir)
    if not folder.is_dir():
        return
    for path in sorted(folder.iterdir()):
        if path.is_dir() and ((path / "session.json").exists() or bool(raw_recordings(path))):
            yield path
