"""An autopilot's MAVLink parameters: the emulated vehicle message by message, and the driver
through pyserial against it on a pty."""

import os

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from tumblecal.algorithms.autopilot import ARDUPILOT, AUTOPILOTS, PX4, uncalibrated_parameters
from tumblecal.drivers.mavlink_emulator import EmulatedAutopilot, PtyAutopilot
from tumblecal.drivers.mavlink_vehicle import MavlinkVehicle
from tumblecal.drivers.pty_device import PtyDevice
from tumblecal.drivers.source import DeviceError, PortError

WAIT_S = 3.0


def ground_station() -> mavlink.MAVLink:
    station = mavlink.MAVLink(None, 255, 190)
    station.robust_parsing = True
    return station


def test_the_emulated_vehicle_answers_as_the_parameter_protocol_says() -> None:
    vehicle = EmulatedAutopilot("px4", uncalibrated_parameters(PX4, 0), system=4)
    station = ground_station()
    (heartbeat,) = station.parse_buffer(vehicle.exchange(b"", 0.0))
    assert heartbeat.get_type() == "HEARTBEAT"
    assert (heartbeat.autopilot, heartbeat.get_srcSystem()) == (mavlink.MAV_AUTOPILOT_PX4, 4)
    assert vehicle.exchange(b"", 0.5) == b""  # a heartbeat a second
    asks = [
        station.param_set_encode(4, 1, b"CAL_MAG0_XOFF", 0.1, 9),
        station.param_request_read_encode(4, 1, b"CAL_ACC0_YSCALE", -1),
        station.param_request_read_encode(4, 1, b"CAL_MAG1_XOFF", -1),  # a sensor it lacks
    ]
    answers = station.parse_buffer(vehicle.exchange(b"".join(m.pack(station) for m in asks), 1.5))
    assert [m.get_type() for m in answers] == ["HEARTBEAT", "PARAM_VALUE", "PARAM_VALUE"]
    assert (answers[1].param_id, answers[1].param_value) == ("CAL_MAG0_XOFF", np.float32(0.1))
    assert (answers[2].param_id, answers[2].param_value) == ("CAL_ACC0_YSCALE", 1.0)
    assert vehicle.values["CAL_MAG0_XOFF"] == np.float32(0.1)
    assert vehicle.sets == 1
    # a vehicle never calibrated: zero offsets, unit scales, ArduPilot's COMPASS_SCALE unused
    blank = uncalibrated_parameters(ARDUPILOT, 2)
    assert blank["COMPASS_SCALE2"] == 0.0
    assert blank["COMPASS_DIA2_Y"] == blank["INS_ACC2SCAL_Z"] == 1.0
    assert str(blank["INS_GYR2OFFS_X"]) == "0.0"


class Noisy(EmulatedAutopilot):
    """A vehicle on a noisy line: junk before each of its answers."""

    def exchange(self, received: bytes, now: float) -> bytes:
        answer = super().exchange(received, now)
        return b"\x00\x13junk\r\n" + answer if answer else answer


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_parameters_are_read_and_set_through_pyserial(autopilot) -> None:
    first = 1 if autopilot == "ardupilot" else 0
    values = uncalibrated_parameters(AUTOPILOTS[autopilot], first)
    name = "COMPASS_OFS_X" if autopilot == "ardupilot" else "CAL_MAG0_XOFF"
    with PtyAutopilot(Noisy(autopilot, values, system=7)) as device:
        link = MavlinkVehicle(device.path)
        try:
            vehicle = link.heartbeat(WAIT_S)
            assert (vehicle.autopilot, vehicle.system, vehicle.component) == (autopilot, 7, 1)
            assert link.read(values) == values
            landed = link.set({name: 12.3456789})
        finally:
            link.close()
    assert landed == {name: float(np.float32(12.3456789))}
    assert device.autopilot.values[name] == landed[name]


def test_a_parameter_the_vehicle_lacks_or_never_sends_back_is_left_out() -> None:
    values = uncalibrated_parameters(ARDUPILOT, 1)
    deaf = EmulatedAutopilot("ardupilot", values, deaf_to=["INS_ACCSCAL_Y"])
    with PtyAutopilot(deaf) as device:
        link = MavlinkVehicle(device.path)
        try:
            link.heartbeat(WAIT_S)
            read = link.read(["COMPASS_OFS_X", "COMPASS_OFS3_X"])
            landed = link.set({"COMPASS_OFS_X": 5.0, "INS_ACCSCAL_Y": 1.01})
        finally:
            link.close()
    assert read == {"COMPASS_OFS_X": 0.0}
    assert landed == {"COMPASS_OFS_X": 5.0}


class Silent(PtyDevice):
    """A port on which nothing talks."""

    def exchange(self, received: bytes, now: float) -> bytes:
        return b""


class Generic(EmulatedAutopilot):
    """A MAVLink device that is not ArduPilot or PX4: MAV_AUTOPILOT_GENERIC's heartbeat."""

    def __init__(self) -> None:
        super().__init__("px4", {})
        self._code = mavlink.MAV_AUTOPILOT_GENERIC


def test_a_port_without_an_autopilot_is_said_in_one_line() -> None:
    with Silent("silent") as device:
        link = MavlinkVehicle(device.path)
        with pytest.raises(
            DeviceError, match=r"no MAVLink heartbeat on .* in 0\.5 s: check --baud"
        ):
            link.heartbeat(0.5)
        link.close()
    with PtyAutopilot(Generic()) as device:
        link = MavlinkVehicle(device.path)
        with pytest.raises(DeviceError, match=r"MAV_AUTOPILOT \[0\], not ArduPilot's \(3\)"):
            link.heartbeat(WAIT_S)
        link.close()
    reader, writer = os.pipe()
    os.close(writer)
    with pytest.raises(PortError, match="is a pipe"):
        MavlinkVehicle(f"/dev/fd/{reader}")
    os.close(reader)


def test_an_unplugged_cable_is_a_port_error() -> None:
    with PtyAutopilot(
        EmulatedAutopilot("ardupilot", uncalibrated_parameters(ARDUPILOT, 1))
    ) as device:
        link = MavlinkVehicle(device.path)
        link.heartbeat(WAIT_S)
        device.unplug()
        with pytest.raises(PortError):
            link.set({"COMPASS_OFS_X": 5.0})
        link.close()
