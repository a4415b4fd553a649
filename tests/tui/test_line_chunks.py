"""A log read a chunk of lines at a time gives the table the whole log gives, in every format."""

import codecs
import os
import threading
import time

import numpy as np
import pytest

from tests.real_data import real_data_dir
from tests.sources import adafruit_loop, circuitpython_loop
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.table_chunks import table_chunks
from tumblecal.algorithms.tables import read_table
from tumblecal.tui.line_chunks import PAUSE_S, line_chunks

ROWS = "\n".join(f"{i},{i * 2 % 7},{i * 3 % 11}" for i in range(3000))


def logs(folder) -> dict[str, str]:
    """What people log, each with its quirks across many chunks' bounds."""
    rng = np.random.default_rng(0)

    def loops(loop) -> str:
        return "".join(
            loop(
                tuple(rng.normal(size=3)), tuple(30 * rng.normal(size=3)), tuple(rng.normal(size=3))
            )
            for _ in range(400)
        )

    texts = {
        "plain.csv": "ax,ay,az\n" + ROWS,
        "coolterm.csv": "CoolTerm Capture\r\nport COM3\r\n" + ROWS.replace("\n", ",\r\n") + ",\r\n",
        "motioncal.txt": "\n".join(f"Raw:{i},{i},{i},1,2,3,{i},{-i},{i + 1}" for i in range(2000)),
        "spreadsheet.csv": "ax;ay;az\n"
        + "\n".join(f"{i},5;{-i},25;{i % 9},0" for i in range(2000)),
        "noisy.csv": "ax,ay,az\n"
        + "\n".join(f"{i},{i},{i}" if i % 97 else "#garbage" for i in range(5000)),
        "plotter.txt": "\n".join(f"ax:{i},ay:{-i},az:{i % 5}" for i in range(1500)),
        "adafruit.txt": loops(adafruit_loop),
        "circuitpython.txt": loops(circuitpython_loop),
    }
    paths = {}
    for name, text in texts.items():
        paths[name] = folder / name
        paths[name].write_text(text, newline="")
    paths["utf16.csv"] = folder / "utf16.csv"
    paths["utf16.csv"].write_bytes(codecs.BOM_UTF16_LE + ("ax,ay,az\n" + ROWS).encode("utf-16-le"))
    return paths


def chunked(path, lines: int):
    with open(path, "rb") as stream:
        return list(table_chunks(line_chunks(stream, str(path), lines=lines), str(path)))


def assert_same_table(path, lines: int) -> None:
    whole, parts = read_table(path), chunked(path, lines)
    np.testing.assert_array_equal(np.vstack([part.data for part in parts]), whole.data)
    assert {part.columns for part in parts} == {whole.columns}
    assert sorted(entry for part in parts for entry in part.skipped) == sorted(whole.skipped)
    assert parts[0].counts_per_unit == whole.counts_per_unit


@pytest.mark.parametrize("lines", [7, 300, 20_000])
def test_every_format_reads_as_its_whole_log(tmp_path, lines: int) -> None:
    for path in logs(tmp_path).values():
        assert_same_table(path, lines)


def test_the_real_recordings_read_as_their_whole_files() -> None:
    for path in sorted(real_data_dir().glob("*/*.csv")):
        assert_same_table(path, 97)


def test_rows_that_change_width_part_way_are_refused_where_they_do(tmp_path) -> None:
    log = tmp_path / "two.csv"
    log.write_text("ax,ay,az\n" + ROWS + "\n" + "\n".join("1,2" for _ in range(400)) + "\n")
    with pytest.raises(CalibrationError, match=r"from about line 3001 the rows hold 2 values"):
        chunked(log, 1000)


def test_a_pipe_passes_on_its_lines_when_it_pauses() -> None:
    """A log still being written is read as it comes, not once it ends."""
    read, write = os.pipe()
    lines = [f"{i},{i},{i}\n".encode() for i in range(250)]
    os.write(write, b"".join(lines[:240]))

    def finish() -> None:
        time.sleep(5 * PAUSE_S)
        os.write(write, b"".join(lines[240:]))
        os.close(write)

    threading.Thread(target=finish, daemon=True).start()
    with os.fdopen(read, "rb") as stream:
        started = time.monotonic()
        chunks = line_chunks(stream, "pipe")
        first = next(chunks)
        waited = time.monotonic() - started
        rest = [line for chunk in chunks for line in chunk]
    assert len(first) == 240
    assert waited < 4 * PAUSE_S  # before the writer's last lines
    assert len(first) + len(rest) == 250


def test_a_crlf_split_between_two_reads_is_one_line_break() -> None:
    read, write = os.pipe()
    os.write(write, b"1,2,3\r")

    def finish() -> None:
        time.sleep(3 * PAUSE_S)
        os.write(write, b"\n4,5,6\r\n")
        os.close(write)

    threading.Thread(target=finish, daemon=True).start()
    with os.fdopen(read, "rb") as stream:
        assert [line for chunk in line_chunks(stream, "pipe") for line in chunk] == [
            "1,2,3",
            "4,5,6",
        ]
