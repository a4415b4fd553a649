"""Where a command's output goes: a file written whole, or stdout for `-`; and readable lines
on a terminal."""

import os
import re
import shutil
import sys
import textwrap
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


# what a wrapped line's rest is indented under: a warning's or note's text, or the text after a
# summary's label column ("fit         model ...")
LINE_HEAD = re.compile(r"\s*(?:warning: |note: |! |\S+(?: \S+)? {2,})?")


def say(text: str, file: TextIO | None = None) -> None:
    """Print `text`; on a terminal, each line wider than it is wrapped under its own text, so a
    warning reads whole at 80 columns over SSH. A file or pipe gets every line whole, for a
    script to grep."""
    file = file or sys.stdout
    if file.isatty():
        width = _width(file)
        text = "\n".join(_wrapped(line, width) for line in text.split("\n"))
    print(text, file=file)


def _width(terminal: TextIO) -> int:
    """The columns of the terminal `terminal` is, or COLUMNS where set: stderr's terminal may
    be another than stdout's, or stdout a pipe."""
    if not os.environ.get("COLUMNS"):
        try:
            return os.get_terminal_size(terminal.fileno()).columns
        except (AttributeError, ValueError, OSError):  # no descriptor, or not a terminal's
            pass
    return shutil.get_terminal_size().columns


def _wrapped(line: str, width: int) -> str:
    if len(line) <= width:
        return line
    head = LINE_HEAD.match(line)
    indent = len(head.group(0)) if head else 0
    if indent > width // 3:  # a long label leaves too narrow a column: indent a little
        indent = len(line) - len(line.lstrip()) + 4
    return textwrap.fill(
        line, width, subsequent_indent=" " * indent, break_long_words=False, break_on_hyphens=False
    )
