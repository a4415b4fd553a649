"""A recording's lines a chunk at a time, from its file or a pipe: a log of any length is read
in the memory of a chunk, and one still being written has its lines passed on as they come
(`tail -f imu.log | tumblecal apply ... - -o -`).

The lines are those `tables.decode_text` and `str.splitlines` make of the whole log: UTF-8, or
UTF-16 where a byte-order mark says so, undecodable bytes as U+FFFD.
"""

import codecs
import os
import select
import stat
from collections.abc import Iterator
from typing import BinaryIO

from tumblecal.algorithms.tables import TableError

CHUNK_LINES = 20_000  # lines passed on at once: about a megabyte of a nine-axis log
READ_BYTES = 1 << 16
PAUSE_S = 0.2  # a pipe quiet this long has its lines so far passed on: a log being written


def _read(descriptor: int, name: str) -> bytes:
    try:
        return os.read(descriptor, READ_BYTES)
    except OSError as error:  # the input's, said as such, never as the output's
        raise TableError(f"{name}: cannot be read ({error.strerror})") from None


def _quiet(descriptor: int) -> bool:
    """Whether nothing more comes within PAUSE_S."""
    return not select.select([descriptor], [], [], PAUSE_S)[0]


def line_chunks(
    stream: BinaryIO, name: str, head: bytes = b"", lines: int = CHUNK_LINES
) -> Iterator[list[str]]:
    """The lines of `stream` (after the bytes `head` already read from it), `lines` at a time,
    or, from a pipe, those that have come when it pauses."""
    descriptor = stream.fileno()
    piped = not stat.S_ISREG(os.fstat(descriptor).st_mode)
    data = head or _read(descriptor, name)
    utf16 = data.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE))
    decoder = codecs.getincrementaldecoder("utf-16" if utf16 else "utf-8")(errors="replace")
    part = ""  # the text after the last whole line so far
    pending: list[str] = []
    while data:
        whole = (part + decoder.decode(data)).splitlines(keepends=True)
        # the last line goes on where it has no end yet, or ends in a \r a \n may follow
        part = whole.pop() if whole and (whole[-1].endswith("\r") or not _ended(whole[-1])) else ""
        pending += [line[:-2] if line.endswith("\r\n") else line[:-1] for line in whole]
        while len(pending) >= lines:
            yield pending[:lines]
            pending = pending[lines:]
        if piped and pending and _quiet(descriptor):
            yield pending
            pending = []
        data = _read(descriptor, name)
    pending += (part + decoder.decode(b"", final=True)).splitlines()
    if pending:
        yield pending


def _ended(line: str) -> bool:
    """Whether `line` (from `splitlines(keepends=True)`) ends in a line break."""
    return line.splitlines() != [line]
