"""A log read a chunk of lines at a time, for what corrects it row by row (`apply`): a log of any
length in the memory of a chunk, and one still being written as its lines arrive.

Each chunk is read as `tables.read_lines` reads a whole log, after the lines that come before
the log's first row of data (its preamble and header), so every chunk names the same columns.
A log whose rows change width part way is refused where they do. An Adafruit example's log,
whose loops may straddle two chunks, is read whole.
"""

from collections.abc import Iterable, Iterator
from dataclasses import replace

from tumblecal.algorithms.tables import EVENT_LOG_LINES, Table, TableError, parse_line, read_lines


def _first_row(lines: list[str]) -> int | None:
    """The index of the first line that is a row of numbers, if any."""
    for index, text in enumerate(lines):
        line = parse_line(text)
        if line is not None and line.numbers is not None:
            return index
    return None


def table_chunks(chunks: Iterable[list[str]], source: str) -> Iterator[Table]:
    """Tables of the same columns, one a chunk of lines (the first once a row of numbers has
    come), their lines numbered as in the whole log."""
    pending: list[str] = []
    remaining = iter(chunks)
    start = None
    for chunk in remaining:
        if start is None and (found := _first_row(chunk)) is not None:
            start = len(pending) + found  # searched for once, in the chunk it came in
        pending += chunk
        # the format is told from the first EVENT_LOG_LINES, as of a whole log
        if start is not None and len(pending) >= EVENT_LOG_LINES:
            break
    first = read_lines(pending, source)  # says so where no row came at all
    if first.events is not None:
        yield read_lines(pending + [line for chunk in remaining for line in chunk], source)
        return
    yield first
    assert start is not None  # read_lines found a row
    preamble = pending[:start]
    before = len(pending)  # the log's lines before the next chunk
    for chunk in remaining:
        offset = before - len(preamble)
        before += len(chunk)
        if _first_row(chunk) is None:
            continue  # a chunk of line noise, or of blank lines: nothing to correct
        table = read_lines(preamble + chunk, source, line_offset=offset)
        if table.columns != first.columns or table.data.shape[1] != first.data.shape[1]:
            raise TableError(
                f"{source}: from about line {offset + len(preamble) + 1} the rows hold "
                f"{table.data.shape[1]} values, where those before held {first.data.shape[1]}: "
                "the log holds two recordings; split it where they change"
            )
        # the preamble's lines were the first chunk's to skip
        yield replace(table, skipped=tuple(e for e in table.skipped if e[0] > before - len(chunk)))
