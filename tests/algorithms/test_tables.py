import codecs

import numpy as np
import pytest

from tumblecal.algorithms.errors import BadSamplesError
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.tables import (
    CHUNK_LINES,
    FORMAT_ROWS,
    TableError,
    format_rows,
    parse_table,
    read_lines,
    read_table,
)


def test_coolterm_capture_with_preamble_quotes_and_blank_column() -> None:
    text = (
        "CoolTerm Capture 2026-12-01 10:00:00\n"
        "\n"
        "t_s,mx,my,mz,\n"
        '"0.00","-322","140","-187",\n'
        "0.01,-311,152,-169,\n"
        "garbage \x00\xff line\n"
        "0.02,-311,152\n"
        "0.03,-300,150,-170,\n"
    )
    table = parse_table(text, "capture.txt")
    np.testing.assert_array_equal(table.select(None, "mag")[:, 0], [-322, -311, -300])
    assert table.columns == ("t_s", "mx", "my", "mz")
    np.testing.assert_allclose(table.times_s(), [0, 0.01, 0.03])
    assert [line for line, _ in table.skipped] == [1, 6, 7]  # the header is read, not skipped


def test_putty_log_without_header_and_motioncal_raw_lines() -> None:
    putty = parse_table("=~=~=~=~=~=~=~= PuTTY log 2026.12.01 =~=~=~=~=~=~=~=\n1 2 3\n4 5 6\n")
    assert putty.data.shape == (2, 3)
    assert putty.columns is None
    raw = parse_table("Raw:1,2,3,4,5,6,7,8,9\nRaw:10,20,30,40,50,60,70,80,90\n")
    np.testing.assert_array_equal(raw.select(None, "mag"), [[7, 8, 9], [70, 80, 90]])
    np.testing.assert_array_equal(raw.select("gx,gy,gz"), [[4, 5, 6], [40, 50, 60]])


def test_the_planes_two_columns_are_found_by_name_past_a_time_column() -> None:
    named = parse_table("t_s,y,x\n0,2,1\n0.1,4,3\n")
    np.testing.assert_array_equal(named.select(None, "xy"), [[1, 2], [3, 4]])
    untimed = parse_table("t_s,u,v,w\n0,1,2,3\n0.1,4,5,6\n")
    np.testing.assert_array_equal(untimed.select(None, "xy"), [[1, 2], [4, 5]])
    with pytest.raises(TableError, match="with no x, y: pick two with --columns"):
        parse_table("t_s,ax,ay,az\n0,1,2,3\n").select(None, "xy")
    with pytest.raises(TableError, match=r"names 3 column.*the 2D ellipse has two"):
        parse_table("1,2,3\n").select("0,1,2", "xy")


def test_unusable_files_are_refused_with_the_reason(tmp_path) -> None:
    with pytest.raises(TableError, match="no rows of numbers"):
        parse_table("just words\nand more words\n")
    with pytest.raises(BadSamplesError, match="line 3"):
        parse_table("1,2,3\n4,5,6\n7,nan,9\n")
    with pytest.raises(TableError, match="no such file"):
        read_table(tmp_path / "missing.csv")
    with pytest.raises(TableError, match="no column named"):
        parse_table("a,b,c\n1,2,3\n").select("x,y,z")


def test_npy_arrays_are_read_without_pickle(tmp_path) -> None:
    np.save(tmp_path / "tumble.npy", np.arange(12.0).reshape(4, 3))
    assert read_table(tmp_path / "tumble.npy").data.shape == (4, 3)
    np.save(tmp_path / "objects.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(TableError):
        read_table(tmp_path / "objects.npy")


def test_a_text_file_named_npy_is_said_to_be_no_numpy_file(tmp_path) -> None:
    """numpy's own error took it for pickled data and spoke of loading it unsafely."""
    (tmp_path / "tumble.npy").write_text("1,2,3\n4,5,6\n")
    with pytest.raises(TableError, match=r"not a NumPy array file .*name a text recording \.csv"):
        read_table(tmp_path / "tumble.npy")


def test_garbage_bytes_give_a_table_or_a_clear_error(tmp_path) -> None:
    rng = np.random.default_rng(0)
    good = b"t_s,mx,my,mz\n" + b"".join(b"%d,%d,%d,%d\n" % (i, i, -i, 2 * i) for i in range(50))
    for trial in range(200):
        data = bytearray(good)
        for position in rng.integers(0, len(data), size=rng.integers(1, 20)):
            data[position] = int(rng.integers(0, 256))  # line noise on a serial capture
        path = tmp_path / f"noisy{trial}.csv"
        path.write_bytes(bytes(data))
        try:
            table = read_table(path)
        except (TableError, BadSamplesError) as error:
            message = str(error)
        else:
            assert np.isfinite(table.data).all()
            assert len(table.data) + len(table.skipped) >= 40
            continue
        assert str(path) in message


@pytest.mark.parametrize(
    "text",
    [
        "t_s,mx,my,mz\n0,1,2,3\n0.01,-4.5,5e3,6\n",
        "logger v2\nsensor on\n\nax ay az\n1 2 3\n\n4 5 6\n",
        "1;2;3\n4;5;6\n",
        "a\tb\tc\n1\t2\t3\n",
        "x, y, z\n1, 2, 3\n4, 5, 6\n",
        "\ufeffmx,my,mz\r\n1,2,3\r\n",
        "# comment\n1,2,3\n4,5,6\n",
        "1,2,3\n4,5\n7,8,9\n",
        '"1","2","3"\n4,5,6\n',
        "1,2,3,\n4,5,6,\n",
        "1,2,3\nhello\n4,5,6\n",
        "mx;my;mz\n1,5;-2,25;3\n4;5,125;-6,5\n",  # a decimal comma's spreadsheet
    ],
)
def test_logs_read_in_runs_read_as_line_by_line(text: str) -> None:
    alone = read_lines(text.splitlines(), "log.csv", chunk=0)  # every line by itself
    for chunk in (1, 2, 3, CHUNK_LINES):  # numpy's parser on runs of lines, cut anywhere
        fast = read_lines(text.splitlines(), "log.csv", chunk=chunk)
        np.testing.assert_array_equal(fast.data, alone.data)
        assert (fast.columns, fast.skipped) == (alone.columns, alone.skipped)


def test_a_spreadsheet_of_decimal_commas_reads_as_one_of_points() -> None:
    # Excel or LibreOffice in a German or French locale: fields by `;`, numbers by `,`
    points = ["t_s;mx;my;mz", "0.00;17.914;-13.112;41.107", '0.01;"-1.5";2.25e-3;3']
    commas = [line.replace(".", ",") for line in points]
    commas.insert(2, "17,9;oops;41,1")  # line noise is still skipped, and said
    for chunk in (0, CHUNK_LINES):
        read = read_lines(commas, "log.csv", chunk=chunk)
        np.testing.assert_array_equal(
            read.data, [[0, 17.914, -13.112, 41.107], [0.01, -1.5, 2.25e-3, 3]]
        )
        assert read.columns == ("t_s", "mx", "my", "mz")
        assert read.skipped == ((3, "not a row of numbers"),)


def test_a_serial_plotter_log_of_name_value_pairs_reads_as_a_table_of_those_names() -> None:
    lines = [
        "BNO055 ready",
        "ax:12,ay:-3,az:1000,mx:-20,my:15,mz:40",
        "ax:13,ay:-2,az:999,mx:-21,my:16,mz:41",
        "ax: 14, ay: -1, az: 998, mx:-22, my:17, mz:42",
    ]
    for chunk in (0, CHUNK_LINES):
        table = read_lines(lines, "plotter.log", chunk=chunk)
        assert table.columns == ("ax", "ay", "az", "mx", "my", "mz")
        np.testing.assert_array_equal(
            table.select(None, "mag"), [[-20, 15, 40], [-21, 16, 41], [-22, 17, 42]]
        )
        assert table.skipped == ((1, "header or preamble"),)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", ""])
def test_a_row_with_a_value_that_is_no_reading_is_said_with_its_line(value: str) -> None:
    lines = ["mx,my,mz", "1,2,3", "4,5,6", f"7,{value},9", "1,1,1"]
    for chunk in (0, CHUNK_LINES):
        with pytest.raises(BadSamplesError) as refused:
            read_lines(lines, "log.csv", chunk=chunk)
        assert str(refused.value) == (
            "log.csv: 1 row(s) have empty, NaN or infinite values (first at line 4): repair or "
            "remove them"
        )


def test_a_long_log_with_line_noise_reads_as_line_by_line(tmp_path) -> None:
    rng = np.random.default_rng(0)
    rows = rng.integers(-30000, 30000, size=(20_000, 7)).astype(float)
    lines = ["t_s,ax,ay,az,mx,my,mz", *format_rows(rows).splitlines()]
    for position in rng.integers(1, len(lines), size=12):  # serial line noise, here and there
        lines[position] = lines[position][:5] + "\x00\xff" + lines[position][9:]
    lines.insert(7000, "1,2,3")  # a short row
    lines.insert(9000, "nan,1,2,3,4,5,6")
    with pytest.raises(BadSamplesError) as alone:
        read_lines(lines, "long.csv", chunk=0)
    with pytest.raises(BadSamplesError) as fast:
        read_lines(lines, "long.csv")
    assert str(fast.value) == str(alone.value)  # the NaN, said with its line
    del lines[9000]
    alone_table = read_lines(lines, "long.csv", chunk=0)
    fast_table = read_lines(lines, "long.csv")
    np.testing.assert_array_equal(fast_table.data, alone_table.data)
    assert fast_table.skipped == alone_table.skipped
    assert len(fast_table.skipped) >= 13
    assert fast_table.columns == ("t_s", "ax", "ay", "az", "mx", "my", "mz")


def test_logs_no_line_of_which_is_plain_read_as_line_by_line() -> None:
    rows = np.random.default_rng(1).integers(-3000, 3000, size=(3000, 9))
    motioncal = ["Raw:" + ",".join(map(str, row)) for row in rows]
    coolterm = [",".join(map(str, row)) + "," for row in rows]  # a trailing comma on every line
    for lines in (motioncal, coolterm[:1500] + motioncal[1500:], coolterm[:1500] + [
        ",".join(map(str, row)) for row in rows[1500:]
    ]):  # fmt: skip
        alone = read_lines(lines, "log.txt", chunk=0)
        for chunk in (50, CHUNK_LINES):
            runs = read_lines(lines, "log.txt", chunk=chunk)
            np.testing.assert_array_equal(runs.data, alone.data)
            assert (runs.columns, runs.skipped) == (alone.columns, alone.skipped)


def test_utf16_logs_are_read_by_their_byte_order_mark(tmp_path) -> None:
    text = "t_s,mx,my,mz\r\n0,1,2,3\r\n0.01,4,5,6\r\n"
    for encoding in ("utf-16", "utf-16-be", "utf-8-sig"):
        path = tmp_path / f"{encoding}.csv"
        body = text.encode(encoding)
        path.write_bytes(codecs.BOM_UTF16_BE + body if encoding == "utf-16-be" else body)
        table = read_table(path)
        assert table.columns == ("t_s", "mx", "my", "mz"), encoding
        np.testing.assert_array_equal(table.select(None, "mag"), [[1, 2, 3], [4, 5, 6]])


def test_a_header_naming_another_sensor_is_not_taken_for_this_one() -> None:
    table = parse_table("t_s,mx,my,mz\n0,1,2,3\n0.01,4,5,6\n", "mag.csv")
    np.testing.assert_array_equal(table.select(None, "mag"), [[1, 2, 3], [4, 5, 6]])
    with pytest.raises(TableError, match="no ax, ay, az: check --sensor"):
        table.select(None, "accel")
    np.testing.assert_array_equal(table.select("mx,my,mz", "accel"), [[1, 2, 3], [4, 5, 6]])
    # names it does not know leave the first three columns, as a file without a header does
    np.testing.assert_array_equal(parse_table("x,y,z\n1,2,3\n").select(None, "accel"), [[1, 2, 3]])


@pytest.mark.parametrize("start", [0.0, 12.5, 3600.0, 259_200.0, 1_765_781_234.567])
def test_written_times_keep_their_microseconds_at_any_size(start: float) -> None:
    """A session's raw rows are written as text: a log's epoch time (1.7e9 s) once came back to
    the nearest 10 s. Now every column keeps 6 decimals, and whole counts stay integers."""
    times = start + np.arange(500) * 0.010001
    rows = np.column_stack([times, np.arange(500) - 250])
    text = format_rows(rows)
    back = np.array([[float(v) for v in line.split(",")] for line in text.splitlines()])
    assert np.max(np.abs(back - rows)) <= 5e-7
    assert text.splitlines()[1].endswith(",-249")


def test_rows_formatted_in_blocks_read_back_whole_and_in_order() -> None:
    """Made Python floats a block at a time (for the memory), one format for the whole table:
    a column whole in every row stays integer past the first block."""
    n = 2 * FORMAT_ROWS + 3
    rows = np.column_stack([np.arange(n) / 100, np.arange(n) % 7 - 3])
    rows[-1, 0] = 1.25  # the one non-integer value after the first block's
    text = format_rows(rows, prefix="accel,")
    lines = text.splitlines()
    assert len(lines) == n
    assert text.endswith("\n")
    assert lines[FORMAT_ROWS] == f"accel,{FORMAT_ROWS / 100:.9g},{FORMAT_ROWS % 7 - 3}"
    back = np.array([[float(v) for v in line.split(",")[1:]] for line in lines])
    np.testing.assert_array_equal(back, rows)


def test_a_logs_epoch_time_is_recorded_as_it_was(tmp_path) -> None:
    log = tmp_path / "epoch.csv"
    log.write_text("t_s,mx,my,mz\n" + "".join(f"{1765781234.567 + k / 100:.3f},{k},{-k},7\n"
                                               for k in range(50)))  # fmt: skip
    source = read_table(log)
    session = Session.create(tmp_path, "epoch", {})
    with session.begin_step("minmax", list(source.columns), 100.0, {}) as writer:
        writer.append_block(source.data)
    np.testing.assert_array_equal(Session.open(session.path).read_raw("minmax").data, source.data)
