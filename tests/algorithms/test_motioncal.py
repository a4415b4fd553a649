"""MotionCal's calibration packet, against hand-computed bytes and simulated sensors."""

import struct

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.motioncal import (
    LIBRARIES,
    BoardCalibration,
    arduino_float,
    board_maps,
    board_packet,
    crc16,
    echoed_calibration,
    motioncal_document,
)
from tumblecal.algorithms.tables import MOTIONCAL_COUNTS

G0 = 9.80665


def test_the_crc_is_crc16_modbus() -> None:
    assert crc16(b"123456789") == 0x4B37  # the catalogued check value of CRC-16/MODBUS


def test_a_packet_is_the_signature_sixteen_floats_and_its_crc() -> None:
    sent = BoardCalibration(
        np.array([0.5, -0.25, 0.0]),
        np.array([0.01, 0.0, -0.02]),
        np.array([10.0, -20.0, 30.5]),
        48.0,
        np.array([[1.0, 0.5, 0.25], [0.5, 2.0, -1.0], [0.25, -1.0, 4.0]]),
    )
    packet = sent.packet()
    assert len(packet) == 68
    assert packet[:2] == bytes([117, 84])
    floats = struct.unpack("<16f", packet[2:66])
    # MotionCal's order: accel, gyro, hard iron, field, then the soft iron's diagonal and
    # its (0,1), (0,2), (1,2)
    expected = [0.5, -0.25, 0, 0.01, 0, -0.02, 10, -20, 30.5, 48, 1, 2, 4, 0.5, 0.25, -1]
    np.testing.assert_allclose(floats, expected, rtol=1e-7)
    assert packet[2 + 4 * 10 : 2 + 4 * 11] == bytes.fromhex("0000803f")  # 1.0f, LSB first
    assert crc16(packet[:66]) == int.from_bytes(packet[66:], "little")
    assert crc16(packet) == 0
    back = BoardCalibration.of_packet(packet)
    np.testing.assert_allclose(back.mag_softiron, sent.mag_softiron)
    damaged = bytearray(packet)
    damaged[20] ^= 0x01
    with pytest.raises(ValueError, match="CRC"):
        BoardCalibration.of_packet(bytes(damaged))


def test_floats_print_as_arduino_prints_them() -> None:
    assert arduino_float(1.23456, 4) == "1.2346"
    assert arduino_float(0.0005, 3) == "0.001"  # half up
    assert arduino_float(-0.0004, 3) == "-0.000"  # the sign, then the rounded magnitude
    assert arduino_float(-12.3456, 3) == "-12.346"
    assert arduino_float(50, 3) == "50.000"


def test_the_echo_lines_read_back_as_the_calibration_to_their_decimals() -> None:
    held = BoardCalibration(
        np.array([0.1234, 0, 0]), np.zeros(3), np.array([1, 2, 3.0]), 45.0, np.eye(3) * 1.01
    )
    cal1, cal2 = held.echo_lines()
    assert cal1 == "Cal1:0.123,0.000,0.000,0.000,0.000,0.000,1.000,2.000,3.000,45.000"
    echoed = echoed_calibration(cal1, cal2)
    assert echoed is not None
    assert held.echoes(echoed)
    other = BoardCalibration(
        np.array([0.1254, 0, 0]), np.zeros(3), np.array([1, 2, 3.0]), 45.0, np.eye(3) * 1.01
    )
    assert not other.echoes(echoed)
    assert echoed_calibration(cal1, cal2.rsplit(",", 1)[0]) is None  # a line cut short
    assert echoed_calibration("Cal1:noise", cal2) is None


def calibration_of(
    mag_D: np.ndarray, mag_h_ut: np.ndarray, accel_D=None, accel_b_g=None, gyro_bias_dps=None
) -> dict:
    """A calibration file's dict whose fits are the exact inverses of known sensors read in
    MotionCal's counts: `raw = counts * (D @ field + bias)`."""
    counts = MOTIONCAL_COUNTS

    def exact(D: np.ndarray, bias: np.ndarray, sensor: str) -> dict:
        inverse = np.linalg.inv(D)
        return {"A": (inverse / counts[sensor]).tolist(), "b": (-inverse @ bias).tolist()}

    sensors = {"mag": {**exact(mag_D, mag_h_ut, "mag"), "reference_magnitude": 48.0}}
    if accel_D is not None:
        sensors["accel"] = {**exact(accel_D, accel_b_g, "accel"), "reference_magnitude": 1.0}
    if gyro_bias_dps is not None:
        sensors["gyro"] = exact(np.eye(3), gyro_bias_dps, "gyro")
    return {
        "session": "s",
        "revision": "0001",
        "device": {"counts_per_unit": dict(counts)},
        "sensors": sensors,
    }


SOFT = np.array([[1.08, 0.03, -0.02], [0.03, 0.95, 0.01], [-0.02, 0.01, 1.02]])
HARD_UT = np.array([12.0, -30.0, 5.5])


def test_a_symmetric_magnetometer_gives_its_own_hard_and_soft_iron() -> None:
    accel_D = np.diag([1.02, 0.99, 1.01])
    accel_b_g = np.array([0.03, -0.02, 0.05])
    gyro_bias = np.array([0.5, -0.3, 0.2])
    calibration = calibration_of(SOFT, HARD_UT, accel_D, accel_b_g, gyro_bias)
    for name, per_g, per_dps in (("adafruit", G0, np.pi / 180), ("pjrc", 1.0, 1.0)):
        sent = board_packet(calibration, LIBRARIES[name])
        np.testing.assert_allclose(sent.calibration.mag_softiron, np.linalg.inv(SOFT), atol=1e-12)
        np.testing.assert_allclose(sent.calibration.mag_hardiron_ut, HARD_UT, atol=1e-12)
        # the reading that corrects to zero, in the library's units
        np.testing.assert_allclose(sent.calibration.accel_zerog, accel_b_g * per_g, atol=1e-12)
        np.testing.assert_allclose(sent.calibration.gyro_zerorate, gyro_bias * per_dps)
        assert sent.kept == ()
        assert any("accel's offset alone" in note for note in sent.notes)


def test_the_board_corrects_a_turned_fit_to_the_same_field_strength() -> None:
    turn = Rotation.from_rotvec(np.radians(1.0) * np.array([0.6, 0.0, 0.8])).as_matrix()
    calibration = calibration_of(SOFT @ turn.T, HARD_UT)  # a fit that also turns by 1 deg
    sent = board_packet(calibration, LIBRARIES["adafruit"]).calibration
    assert np.allclose(sent.mag_softiron, sent.mag_softiron.T)
    field = 48.0 * Rotation.random(200, random_state=1).apply([1.0, 0.0, 0.0])
    reading_ut = field @ (SOFT @ turn.T).T + HARD_UT  # what the board's library reads
    corrected = (reading_ut - sent.mag_hardiron_ut) @ sent.mag_softiron.T  # its calibrate()
    np.testing.assert_allclose(np.linalg.norm(corrected, axis=1), 48.0, rtol=1e-9)
    notes = board_packet(calibration, LIBRARIES["adafruit"]).notes
    assert any("turns its axes by 1.00 deg" in note for note in notes)
    turned_more = Rotation.from_rotvec(np.radians(5.0) * np.array([0, 0, 1.0])).as_matrix()
    with pytest.raises(CalibrationError, match=r"turns its axes by 5\.0 deg"):
        board_packet(calibration_of(SOFT @ turned_more, HARD_UT), LIBRARIES["adafruit"])


def test_what_the_packet_cannot_carry_is_refused() -> None:
    calibration = calibration_of(SOFT, HARD_UT)
    turned = {**calibration, "sensors": {"mag": {**calibration["sensors"]["mag"]}}}
    turned["sensors"]["mag"]["details"] = {"axes": "x, -y, -z"}
    with pytest.raises(CalibrationError, match="turns its axes into the accelerometer's"):
        board_packet(turned, LIBRARIES["adafruit"])
    no_mag = {**calibration, "sensors": {}}
    with pytest.raises(CalibrationError, match="record a tumble or minmax step"):
        board_packet(no_mag, LIBRARIES["adafruit"])
    # fitted to MotionCal's 10 counts per uT, but stated as the BNO055's 16
    stated = {**calibration, "device": {"counts_per_unit": {"mag": 16.0}}}
    with pytest.raises(CalibrationError, match=r"counts are not the board's \(16 per uT"):
        board_packet(stated, LIBRARIES["adafruit"])


def test_a_sensor_the_calibration_lacks_keeps_the_boards_own() -> None:
    board = BoardCalibration(np.array([0.1, 0.2, 0.3]), np.array([0.01, 0.02, 0.03]),
                             np.zeros(3), 50.0, np.eye(3))  # fmt: skip
    sent = board_packet(calibration_of(SOFT, HARD_UT), LIBRARIES["adafruit"], board)
    assert sent.kept == ("accel", "gyro")
    np.testing.assert_allclose(sent.calibration.accel_zerog, board.accel_zerog)
    np.testing.assert_allclose(sent.calibration.gyro_zerorate, board.gyro_zerorate)
    document = motioncal_document(calibration_of(SOFT, HARD_UT), LIBRARIES["adafruit"])
    assert document["zero_for"] == ["accel", "gyro"]
    packet = BoardCalibration.of_packet(bytes(document["bytes"]))
    np.testing.assert_allclose(packet.accel_zerog, 0)
    np.testing.assert_allclose(packet.mag_hardiron_ut, HARD_UT, rtol=1e-6)


def test_what_a_board_holds_reads_back_as_the_calibration_sent() -> None:
    calibration = calibration_of(SOFT, HARD_UT, np.eye(3), np.array([0.03, -0.02, 0.05]),
                                 np.array([0.5, -0.3, 0.2]))  # fmt: skip
    for name in ("adafruit", "pjrc"):
        sent = board_packet(calibration, LIBRARIES[name]).calibration
        maps = board_maps(sent, LIBRARIES[name], MOTIONCAL_COUNTS)
        for sensor, (A, b) in maps.items():
            fit = calibration["sensors"][sensor]
            np.testing.assert_allclose(A, fit["A"], rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(b, fit["b"], rtol=1e-12, atol=1e-12)
