"""The UART framing, byte for byte as the datasheet gives it (BST-BNO055-DS000 section 4.7)."""

import pytest

from tumblecal.drivers import bno055_protocol as p


def test_commands_are_the_datasheet_bytes() -> None:
    assert p.read_command(0x00, 4) == bytes([0xAA, 0x01, 0x00, 0x04])
    assert p.write_command(0x3D, b"\x07") == bytes([0xAA, 0x00, 0x3D, 0x01, 0x07])
    with pytest.raises(ValueError, match=r"1\.\.128"):
        p.read_command(0x08, 129)
    with pytest.raises(ValueError, match="outside the map"):
        p.read_command(0x80, 1)


def test_answers_are_found_behind_line_noise() -> None:
    answer, used = p.parse_answer(b"\xbb\x04\xa0\xfb\x32\x0f", 4)
    assert answer == p.Answer(data=b"\xa0\xfb\x32\x0f")
    assert used == 6
    answer, used = p.parse_answer(b"\x00\x17\xee\x01", None)
    assert answer == p.Answer(status=0x01)
    assert used == 4
    assert answer.ok
    # an 0xEE without a known status, and an 0xBB with the wrong length, are noise too
    answer, used = p.parse_answer(b"\xee\xff\xbb\x09\xbb\x01\x42", 1)
    assert answer == p.Answer(data=b"\x42")
    assert used == 7
    assert not p.Answer(status=p.Status.BUS_OVER_RUN).ok


def test_half_an_answer_waits_and_drops_only_noise() -> None:
    assert p.parse_answer(b"\x55\x55\xbb\x04\xa0", 4) == (None, 2)
    assert p.parse_answer(b"\x55\xee", None) == (None, 1)


def test_data_burst_is_nine_little_endian_int16() -> None:
    values = (1, -1, 1000, -32768, 32767, 16, -16, 0, 258)
    data = p.pack_data(values)
    assert data[:4] == b"\x01\x00\xff\xff"
    assert p.unpack_data(data) == values
    assert p.unpack_data(p.pack_data([40000, -40000, 0, 0, 0, 0, 0, 0, 0]))[:2] == (32767, -32768)
    assert p.status_name(0x07) == "bus over run"
