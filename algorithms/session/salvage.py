"""Keep the readable rows of a step's damaged raw file, where no copy of it is left.

A sync tool that stopped partway, a failing disk or a slip of an editor can cut a recorded
file short, garble a line, or change it after capture, and then `check` and `replay` refuse the
step. With no copy to restore, its intact rows are still the recording: salvaging makes them
the step's file again, byte for byte, after copying the file as it was aside, and the manifest
says so, so nothing is lost and a replay fits the rows that are left.
"""

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.errors import (
    HashMismatchError,
    MissingRawFileError,
    RawFileError,
    SessionError,
)
from tumblecal.algorithms.session.files import atomic_write_text, copy_aside
from tumblecal.algorithms.session.names import iso_utc, utc_now
from tumblecal.algorithms.session.raw import is_row, read_raw_file


@dataclass(frozen=True, eq=False)
class Salvage:
    """A step's file made of its readable rows: how many, the lines left out (numbered as in
    the damaged file), where that file was copied, and what was wrong with it."""

    step: str
    rows: int
    left_out: tuple[int, ...]
    kept_as: Path
    damage: str


def salvage_step(session: Session, step: str) -> Salvage:
    """Make a damaged raw file of `step` its readable rows, under the session's lock.

    A row is a line of the step's columns' count of finite numbers ending in a newline (a last
    line cut short may have lost digits). The header is written from the manifest's columns.
    The step keeps its status; its row count and, once complete, its hash become those of the
    rows kept, and `salvaged` in its record says when, from what and what was left out.
    Refused for a file that reads as it should, a missing one, one with no readable row, and
    a step being recorded.
    """
    if step not in session.steps:
        raise SessionError(f"{session.id} holds no {step} step: `tumblecal check` lists them")
    with session.changing():
        session.refuse_if_recorded_now(step)
        record: dict[str, Any] = session.steps[step]
        path = session.raw_path(step)
        try:  # as `read_raw` reads it, without its pointer to here
            read_raw_file(path, record.get("status") == "complete", record.get("sha256"))
        except (RawFileError, HashMismatchError) as error:
            damage = str(error)
        except MissingRawFileError:
            raise SessionError(
                f"{path} is missing: there is no row of {step} to keep; restore the file from a "
                "copy, or record the step again in a new session"
            ) from None
        else:
            raise SessionError(
                f"{step} in {session.id} reads as it should: nothing to salvage (`tumblecal "
                f"check {session.path}` verifies every file)"
            )
        content = path.read_bytes()
        columns = list(record["columns"])
        kept, left_out = _readable_lines(content, len(columns))
        if not kept:
            raise SessionError(
                f"{path} holds no readable row of {step} ({damage}): there is nothing to keep; "
                "restore the file from a copy, or record the step again in a new session"
            )
        kept_as = copy_aside(path)
        text = ",".join(columns) + "\n" + "".join(kept)
        atomic_write_text(path, text)
        salvaged = {
            "at_utc": iso_utc(utc_now()),
            "kept_as": f"raw/{kept_as.name}",
            "damage": damage,
            "rows_before": record.get("samples"),
            "sha256_before": record.get("sha256"),
            "left_out_lines": list(left_out),
        }
        record["samples"] = len(kept)
        if record.get("status") == "complete":
            record["sha256"] = hashlib.sha256(text.encode()).hexdigest()
        record["salvaged"] = [*record.get("salvaged", []), salvaged]
    return Salvage(step, len(kept), left_out, kept_as, damage)


def _readable_lines(content: bytes, width: int) -> tuple[list[str], tuple[int, ...]]:
    """The rows' lines of a raw file (its header skipped), and the numbers of those that are
    no row, counting the header as line 1."""
    lines = content.decode("utf-8", errors="replace").split("\n")[1:]
    kept, left_out = [], []
    last = len(lines) - 1  # what follows the last newline: empty, or a line cut short
    for number, line in enumerate(lines, start=2):
        if number - 2 == last:
            if line:
                left_out.append(number)
            break
        if is_row(line, width):
            kept.append(line + "\n")
        else:
            left_out.append(number)
    return kept, tuple(left_out)
