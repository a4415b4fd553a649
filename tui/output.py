"""Where a command's output goes: a file written whole, or stdout for `-`."""

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

from tumblecal.algorithms.session.files import atomic_writer


class OutputError(Exception):
    """An output path that cannot be written, with what to do about it."""


def write_output(path: Path, text: str) -> None:
    """Write `text` whole to `path` (atomically: no half-written file), or to stdout for `-`
    (see `output_to`)."""
    with output_to(path) as handle:
        handle.write(text)
        handle.flush()


@contextmanager
def output_to(path: Path) -> Iterator[TextIO]:
    """A handle to write `path` a piece at a time: stdout for `-` (flush each piece for a
    reader downstream to have it at once); else a file renamed into place once the block
    ends, so an error part way leaves no half-written file.

    A device, pipe or socket (`/dev/null`, `/dev/stdout`, a named pipe) is written to, never
    replaced by a file; a link to a file keeps being a link, and the file it names is written.
    """
    if str(path) == "-":
        yield sys.stdout
        return
    if path.exists() and not path.is_file() and not path.is_dir():  # both follow links
        try:
            with open(path, "w", encoding="utf-8") as handle:
                yield handle
        except OSError as error:
            raise OutputError(f"{path}: cannot be written ({error.strerror})") from error
        return
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    if not path.parent.is_dir():
        raise OutputError(f"{path}: the folder {path.parent} does not exist; create it first")
    if path.is_dir():
        raise OutputError(f"{path} is a folder; give a file name")
    with atomic_writer(path, elsewhere="give a file on another disk or folder") as handle:
        yield handle


def named(path: Path) -> str:
    """The output as a message names it."""
    return "stdout" if str(path) == "-" else str(path)


def report(path: Path, message: str) -> None:
    """Say what was written: on stderr when the data itself went to stdout."""
    print(message, file=sys.stderr if str(path) == "-" else sys.stdout)
