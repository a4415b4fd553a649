"""USB-HID reports, from an injected device: this machine has no USB (hid.enumerate() is [])."""

import re
import struct

import numpy as np
import pytest

from tumblecal.drivers.source import NINE_AXES, PortError
from tumblecal.drivers.usb_hid import BRIDGE_LAYOUT, ReportLayout, UsbHid


class FakeHid:
    """cython-hidapi's device as the driver uses it: reports queued, then the cable pulled."""

    def __init__(self, reports: list[bytes], fail_open: bool = False) -> None:
        self.reports = list(reports)
        self.fail_open = fail_open
        self.opened: tuple[object, ...] = ()
        self.unplugged = False

    def open(self, vendor_id: int, product_id: int) -> None:
        if self.fail_open:
            raise OSError("open failed")
        self.opened = (vendor_id, product_id)

    def open_path(self, path: bytes) -> None:
        self.opened = (path,)

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
        if self.reports:
            return list(self.reports.pop(0))[:max_length]
        if self.unplugged:
            raise OSError("read error")
        # cython-hidapi calls hid_read for a timeout of 0: it blocks until a report comes
        assert timeout_ms > 0, "a blocking read: it would wait for a report forever"
        return []

    def close(self) -> None:
        """Nothing held."""


def report(report_id: int, *values: int) -> bytes:
    return bytes([report_id]) + struct.pack(f"<{len(values)}h", *values)


def test_reports_of_the_declared_layout_become_rows() -> None:
    fake = FakeHid(
        [report(1, *range(-4, 5)), report(2, 1, 2), report(1, 1, 2), report(1, *range(9))]
    )
    source = UsbHid(0x2341, 0x8036, device_factory=lambda: fake)
    rows = source.read(0.05)
    assert fake.opened == (0x2341, 0x8036)
    np.testing.assert_array_equal(rows[:, 1:], [list(range(-4, 5)), list(range(9))])
    assert source.skipped == 2  # another report id, and a short report
    assert source.device()["report"]["fields"] == list(BRIDGE_LAYOUT.fields)


def test_a_declared_layout_with_another_type_and_offset() -> None:
    layout = ReportLayout(report_id=5, offset=2, fields=("mx", "my", "mz"), field_format="<f")
    fake = FakeHid([bytes([5, 0]) + struct.pack("<3f", 1.5, -2.0, 30.25)])
    source = UsbHid(path=b"/dev/hidraw3", layout=layout, device_factory=lambda: fake)
    assert source.columns == ("t_s", "mx", "my", "mz")
    np.testing.assert_array_equal(source.read(0.01)[:, 1:], [[1.5, -2.0, 30.25]])


def test_open_failure_and_unplug_are_port_errors() -> None:
    with pytest.raises(PortError, match=r"cannot open the HID device 2341:8036.*udev"):
        UsbHid(0x2341, 0x8036, device_factory=lambda: FakeHid([], fail_open=True))
    fake = FakeHid([report(1, *range(9))])
    source = UsbHid(0x2341, 0x8036, device_factory=lambda: fake)
    assert len(source.read(0.01)) == 1
    fake.unplugged = True
    with pytest.raises(PortError, match="went away"):
        source.read(0.01)


def test_a_device_that_goes_quiet_at_the_deadline_is_not_waited_for() -> None:
    # the one report arrives a hair before the deadline: the next read must still time out
    fake = FakeHid([report(1, *range(9))])

    def clock() -> float:  # 0 s until the report has been read, then 0.1 ms short of 50 ms
        return 0.0 if fake.reports else 0.0499

    source = UsbHid(0x2341, 0x8036, device_factory=lambda: fake, clock=clock)
    rows = source.read(0.05)
    assert len(rows) == 1


def test_a_layout_is_given_as_id_type_and_fields() -> None:
    assert ReportLayout.parse("1:int16:ax,ay,az,mx,my,mz,gx,gy,gz") == BRIDGE_LAYOUT
    layout = ReportLayout.parse("0x10:float32be:_,gx,gy,gz")
    assert (layout.report_id, layout.offset, layout.field_format) == (16, 1, ">f")
    assert layout.columns == ("gx", "gy", "gz")
    assert layout.length == 1 + 4 * 4
    counter_then_rates = bytes([16]) + struct.pack(">4f", 7.0, 0.5, -0.25, 1.0)
    assert layout.unpack(counter_then_rates) == (0.5, -0.25, 1.0)
    assert ReportLayout.parse(layout.text) == layout
    assert BRIDGE_LAYOUT.text == "1:int16:ax,ay,az,mx,my,mz,gx,gy,gz"


def test_a_device_that_numbers_no_reports_is_read_from_its_first_byte() -> None:
    layout = ReportLayout.parse("0:int32:mx,my,mz")
    assert layout.offset == 0
    fake = FakeHid([struct.pack("<3i", 300, -200, 70_000), struct.pack("<2i", 1, 2)])
    source = UsbHid(path=b"/dev/hidraw0", layout=layout, device_factory=lambda: fake)
    np.testing.assert_array_equal(source.read(0.01)[:, 1:], [[300, -200, 70_000]])
    assert (source.skipped, source.last_skip) == (1, "8 bytes, where the layout reads 12")


def test_a_report_of_a_float_that_is_no_number_is_skipped() -> None:
    layout = ReportLayout.parse("07:float32:gx,gy,gz")
    assert layout.report_id == 7
    fake = FakeHid([bytes([7]) + struct.pack("<3f", 1.0, float("nan"), 2.0)])
    source = UsbHid(path=b"/dev/hidraw0", layout=layout, device_factory=lambda: fake)
    assert len(source.read(0.01)) == 0
    assert (source.skipped, source.last_skip) == (1, "a field that is not a finite number")


def test_a_report_longer_than_a_full_speed_one_is_read_whole() -> None:
    # nine float64 after the id: 73 bytes, past the 64 a full-speed device sends at most
    layout = ReportLayout.parse("2:float64:" + ",".join(NINE_AXES))
    values = [0.5 * k for k in range(9)]
    fake = FakeHid([bytes([2]) + struct.pack("<9d", *values), report(1, *range(9))])
    source = UsbHid(0x2341, 0x8036, layout=layout, device_factory=lambda: fake)
    np.testing.assert_array_equal(source.read(0.01)[:, 1:], [values])
    assert source.last_skip == "report id 1, where the layout reads id 2"


def test_a_bridges_own_clock_times_its_rows_and_a_wrapping_counter_is_unwrapped() -> None:
    """A uint16 of ms wraps each 65.5 s; its reports arrive together (one host read), but each
    row keeps the bridge's time, from its first report's. The rates stay signed int16."""
    layout = ReportLayout.parse("1:int16:t_ms=uint16,gx,gy,gz")
    assert layout.columns == ("gx", "gy", "gz")
    assert (layout.clock, layout.codes, layout.length) == ("t_ms", ("H", "h", "h", "h"), 9)
    assert ReportLayout.parse(layout.text) == layout
    ticks = [65_526, 65_531, 0, 5, 10]  # 5 ms apart, wrapping after the second
    fake = FakeHid([struct.pack("<BH3h", 1, t, -100, 200, -300) for t in ticks])
    source = UsbHid(0x2341, 0x8036, layout=layout, device_factory=lambda: fake, clock=lambda: 7.0)
    assert source.columns == ("t_s", "gx", "gy", "gz")
    rows = source.read(0.01)
    np.testing.assert_allclose(rows[:, 0], [0.0, 0.005, 0.010, 0.015, 0.020])
    np.testing.assert_array_equal(rows[:, 1:], [[-100, 200, -300]] * 5)
    assert source.device()["report"]["layout"] == "1:int16:t_ms=uint16,gx,gy,gz"


def test_a_field_of_its_own_type_passed_over_takes_its_own_size() -> None:
    layout = ReportLayout.parse("2:int16:_=float64,ax,ay,az")
    assert layout.length == 1 + 8 + 3 * 2
    report = bytes([2]) + struct.pack("<d3h", 1e300, 1000, -20, 5)
    assert layout.unpack(report) == (1000.0, -20.0, 5.0)


def test_a_float_clock_in_seconds_is_read_as_it_is_and_a_report_it_puts_back_is_skipped() -> None:
    layout = ReportLayout.parse("0:float32:ax,ay,az,t_s")
    times = (12.5, 12.75, 12.6, 13.0)  # the third out of order: it wraps round no counter
    fake = FakeHid([struct.pack("<4f", 0.0, 0.0, 1.0, t) for t in times])
    source = UsbHid(path=b"/dev/hidraw1", layout=layout, device_factory=lambda: fake)
    rows = source.read(0.01)
    np.testing.assert_allclose(rows[:, 0], [0.0, 0.25, 0.5])
    np.testing.assert_array_equal(rows[:, 1:], [[0.0, 0.0, 1.0]] * 3)
    assert (source.skipped, source.last_skip) == (1, "its t_s went back")


@pytest.mark.parametrize(
    ("text", "said"),
    [
        ("1:int16", "is not ID:TYPE:FIELDS, such as 1:int16:ax,ay,az"),
        ("256:int16:ax,ay,az", "report id '256': give 0..255"),
        ("one:int16:ax,ay,az", "report id 'one'"),
        ("1:int8:ax,ay,az", "field type 'int8': give one of int16, uint16"),
        ("1:int16:ax,ay,az,temp", "field 'temp': name each of ax, ay, az"),
        ("1:int16:ax,ay,az,ax", "field ax is named twice"),
        ("1:int16:ax,ay,mz,_", "the fields hold no sensor's three axes"),
        ("1:int16:t_ms,t_us,ax,ay,az", "fields t_ms and t_us are two clocks: name one"),
        ("1:int16:t_ms=int64,ax,ay,az", "field 't_ms=int64': its type is one of int16, uint16"),
    ],
)
def test_a_layout_that_cannot_be_read_says_why(text: str, said: str) -> None:
    with pytest.raises(ValueError, match=re.escape(said)):
        ReportLayout.parse(text)
