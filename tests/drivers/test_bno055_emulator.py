"""The emulated chip, clocked by hand: every answer is exact."""

import numpy as np

from tumblecal.drivers import bno055_protocol as p
from tumblecal.drivers.bno055_emulator import BNO055Chip

COUNTS = np.arange(90).reshape(10, 9) * 7 - 300  # ten distinct samples, mg / (1/16 uT) / (1/16 dps)


def chip() -> BNO055Chip:
    return BNO055Chip(COUNTS, rate_hz=100.0, calib_stat=0b11_10_01_11, temp_c=-5)


def read(c: BNO055Chip, register: int, length: int, now: float) -> bytes:
    answer = c.feed(p.read_command(register, length), now)
    assert answer[:2] == bytes([0xBB, length]), answer
    return answer[2:]


def test_ids_and_zero_data_in_config_mode() -> None:
    c = chip()
    assert read(c, p.CHIP_ID, 4, 0.0) == bytes([0xA0, 0xFB, 0x32, 0x0F])
    assert read(c, p.ACC_DATA, 18, 0.5) == bytes(18)


def test_samples_follow_the_clock_from_leaving_config() -> None:
    c = chip()
    assert c.feed(p.write_command(p.UNIT_SEL, b"\x01"), 0.0) == b"\xee\x01"
    assert c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.AMG])), 1.0) == b"\xee\x01"
    data = read(c, p.ACC_DATA, 46, 1.0 + 0.034)  # the fourth sample since AMG began
    assert p.unpack_data(data[:18]) == tuple(COUNTS[3])
    assert data[p.TEMP - p.ACC_DATA] == 0xFB  # -5 degC as int8
    assert data[p.CALIB_STAT - p.ACC_DATA] == 0b11_10_01_11
    assert p.unpack_data(read(c, p.ACC_DATA, 18, 1.0 + 0.125)) == tuple(COUNTS[2])  # looped


def test_a_host_setting_the_chip_up_again_finds_the_samples_where_it_left_them() -> None:
    """A resumed capture goes on to the sides it had not reached, through a reset too."""
    c = chip()

    def gyro_at(now: float) -> tuple[int, ...]:
        return p.unpack_data(read(c, p.ACC_DATA, 18, now))[6:]

    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.AMG])), 1.0)
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.CONFIG])), 1.055)  # 5.5 samples played
    assert read(c, p.ACC_DATA, 18, 1.5) == bytes(18)
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.AMG])), 2.0)
    assert gyro_at(2.034) == tuple(COUNTS[8, 6:])
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.NDOF])), 2.04)  # one mode to another
    assert gyro_at(2.061) == tuple(COUNTS[1, 6:])  # 11.6 played: looped
    c.feed(p.write_command(p.SYS_TRIGGER, b"\x20"), 2.07)  # reset: back in CONFIG
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.AMG])), 3.0)
    assert gyro_at(3.009) == tuple(COUNTS[3, 6:])  # 13.4 played


def test_turns_start_again_for_a_host_that_sets_the_chip_up_again() -> None:
    c = BNO055Chip(COUNTS, rate_hz=100.0, resting_rows=3)
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.AMG])), 0.0)
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.CONFIG])), 0.2)  # turned, then rested
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.AMG])), 1.0)
    assert p.unpack_data(read(c, p.ACC_DATA, 18, 1.0405))[6:] == tuple(COUNTS[4, 6:])


def test_turns_play_once_and_then_their_last_rows_rest() -> None:
    c = BNO055Chip(COUNTS, rate_hz=100.0, resting_rows=3)
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.AMG])), 0.0)
    # from the ninth sample since AMG began (past the 7 ms switch)
    played = [p.unpack_data(read(c, p.ACC_DATA, 18, 0.0805 + i / 100))[6:] for i in range(7)]
    rows = [8, 9, 7, 8, 9, 7, 8]  # once through, then the last three over again
    assert played == [tuple(COUNTS[row, 6:]) for row in rows]


def test_default_units_are_metres_per_second_squared() -> None:
    c = chip()  # UNIT_SEL left at its power-on value: accel 0.01 m/s^2 per LSB
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.AMG])), 0.0)
    accel = p.unpack_data(read(c, p.ACC_DATA, 18, 0.008))[:3]  # past the 7 ms switch
    assert accel == tuple(round(v * 0.980665) for v in COUNTS[0, :3])


def test_refusals_are_the_datasheet_status_codes() -> None:
    c = chip()
    assert c.feed(b"\x55", 0.0) == b"\xee\x06"  # wrong start byte
    assert c.feed(bytes([0xAA, 0x01, 0x7F, 0x02]), 0.1) == b"\xee\x04"  # past the map
    assert c.feed(bytes([0xAA, 0x01, 0x08, 0x00]), 0.2) == b"\xee\x09"  # zero length
    assert c.feed(p.write_command(p.CHIP_ID, b"\x00"), 0.3) == b"\xee\x05"  # read-only
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.AMG])), 0.4)
    assert c.feed(p.write_command(p.PROFILE, b"\x01"), 0.5) == b"\xee\x05"  # CONFIG only
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.CONFIG])), 0.6)
    assert c.feed(p.write_command(p.PROFILE, b"\x01"), 0.7) == b"\xee\x01"


def test_a_pause_inside_a_command_resets_the_receiver() -> None:
    c = chip()
    assert c.feed(bytes([0xAA, 0x01]), 0.0) == b""
    answer = c.feed(p.read_command(p.CHIP_ID, 1), 0.05)  # 50 ms later: the old half is dropped
    assert answer == b"\xee\x0a\xbb\x01\xa0"


def test_a_mode_switch_keeps_the_chip_busy_for_its_datasheet_time() -> None:
    c = chip()
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.AMG])), 1.0)
    assert c.feed(p.read_command(p.CHIP_ID, 1), 1.005) == b"\xee\x07"  # 7 ms out of CONFIG
    assert c.feed(p.read_command(p.CHIP_ID, 1), 1.008) == b"\xbb\x01\xa0"
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.CONFIG])), 2.0)
    assert c.feed(p.read_command(p.CHIP_ID, 1), 2.015) == b"\xee\x07"  # 19 ms into it
    assert c.feed(p.read_command(p.CHIP_ID, 1), 2.020) == b"\xbb\x01\xa0"


def test_busy_and_reset() -> None:
    c = chip()
    c.busy_until = 1.0
    assert c.feed(p.read_command(p.CHIP_ID, 1), 0.5) == b"\xee\x07"
    assert c.feed(p.read_command(p.CHIP_ID, 1), 1.0) == b"\xbb\x01\xa0"
    c.feed(p.write_command(p.OPR_MODE, bytes([p.Mode.AMG])), 1.1)
    assert c.feed(p.write_command(p.SYS_TRIGGER, b"\x20"), 1.2) == b""  # no answer
    assert c.feed(p.read_command(p.CHIP_ID, 1), 1.5) == b""  # still booting
    assert c.feed(p.read_command(p.OPR_MODE, 1), 1.9) == b"\xbb\x01\x00"  # back, in CONFIG
