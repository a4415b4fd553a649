"""USB-HID reports as a `Source`, for boards that bridge a BNO055 to USB through a microcontroller.

There is no standard BNO055 report, so the layout is declared: a report id, the offset of the
first field, the fields in order, and their type. The default (`BRIDGE_LAYOUT`) is what a bridge
sketch sends most simply: report id 1, then the chip's nine data registers as they are, int16
little-endian accel, mag, gyro X, Y, Z, in the chip's counts (1 mg, 1/16 uT, 1/16 dps). Another
is given as `ReportLayout.parse`'s text, `ID:TYPE:FIELDS` (`--hid-report`).
"""

import math
import struct
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from tumblecal.drivers.source import NINE_AXES, PortError

REPORT_BYTES = 64  # a full-speed device's largest report; a longer layout reads its own length
SKIPPED_FIELD = "_"  # a field the layout passes over: padding, a counter, a sensor not read
FIELD_TYPES = {  # USB is little-endian; a "be" suffix reads a big-endian field
    "int16": "h",
    "uint16": "H",
    "int32": "i",
    "uint32": "I",
    "float32": "f",
    "float64": "d",
}
SENSOR_AXES = (("ax", "ay", "az"), ("mx", "my", "mz"), ("gx", "gy", "gz"))
# a bridge's own clock, in seconds a tick: its rows are timed by it, not on arrival, which the
# host's USB polling and scheduling blur (several reports read at once arrive together)
TIME_FIELDS = {"t_s": 1.0, "t_ms": 1e-3, "t_us": 1e-6}
UNSIGNED = frozenset("HI")  # the struct codes of FIELD_TYPES whose counters wrap round to 0


@dataclass(frozen=True)
class ReportLayout:
    """Where the samples sit in an input report."""

    report_id: int = 1  # 0: the device numbers no reports, and its fields start the report
    offset: int = 1  # first field, counted from the report id byte
    fields: tuple[str, ...] = NINE_AXES  # SKIPPED_FIELD where one is passed over
    field_format: str = "<h"  # struct format of a field: int16 little-endian
    types: tuple[str, ...] = ()  # each field's struct code where not field_format's, else ""

    @classmethod
    def parse(cls, text: str) -> "ReportLayout":
        """A layout from `ID:TYPE:FIELDS`, e.g. `3:int16:t_ms=uint32,ax,ay,az,_,mx,my,mz`: the
        report id (0 where the device numbers none), a type of FIELD_TYPES, and the fields in
        order, of NINE_AXES, TIME_FIELDS or SKIPPED_FIELD, each of TYPE unless `=` gives its own.
        ValueError says what is wrong with it."""
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(
                f"{text!r} is not ID:TYPE:FIELDS, such as 1:int16:{','.join(NINE_AXES)}"
            )
        id_text, type_name, field_text = (part.strip() for part in parts)
        try:
            report_id = int(id_text, 16 if id_text.lower().startswith("0x") else 10)
        except ValueError:
            report_id = -1
        if not 0 <= report_id <= 255:
            raise ValueError(f"report id {id_text!r}: give 0..255 (0 where reports carry none)")
        big = type_name.endswith("be") and type_name[:-2] in FIELD_TYPES
        code = FIELD_TYPES.get(type_name[:-2] if big else type_name)
        if code is None:
            raise ValueError(
                f"field type {type_name!r}: give one of {', '.join(FIELD_TYPES)} (a 'be' suffix "
                "for big-endian)"
            )
        fields, types = [], []
        for field in field_text.split(","):
            name, typed, own = (part.strip() for part in field.partition("="))
            if typed and own not in FIELD_TYPES:
                raise ValueError(
                    f"field {field.strip()!r}: its type is one of {', '.join(FIELD_TYPES)}"
                )
            fields.append(name)
            types.append(FIELD_TYPES[own] if typed else "")
        unknown = [n for n in fields if n not in (*NINE_AXES, *TIME_FIELDS, SKIPPED_FIELD)]
        if unknown:
            raise ValueError(
                f"field {unknown[0]!r}: name each of {', '.join(NINE_AXES)}, a clock "
                f"({', '.join(TIME_FIELDS)}), or {SKIPPED_FIELD} for one passed over"
            )
        named = [n for n in fields if n != SKIPPED_FIELD]
        repeated = sorted({n for n in named if named.count(n) > 1})
        if repeated:
            raise ValueError(f"field {repeated[0]} is named twice")
        clocks = [n for n in named if n in TIME_FIELDS]
        if len(clocks) > 1:
            raise ValueError(f"fields {' and '.join(clocks)} are two clocks: name one")
        if not any(all(axis in named for axis in axes) for axes in SENSOR_AXES):
            raise ValueError(
                "the fields hold no sensor's three axes (ax,ay,az, mx,my,mz or gx,gy,gz)"
            )
        return cls(
            report_id,
            1 if report_id else 0,
            tuple(fields),
            (">" if big else "<") + code,
            tuple(types) if any(types) else (),
        )

    @property
    def codes(self) -> tuple[str, ...]:
        """Each field's struct code, without the byte order."""
        own = self.types or ("",) * len(self.fields)
        return tuple(code or self.field_format[1:] for code in own)

    @property
    def named(self) -> tuple[str, ...]:
        """The fields `unpack` returns, in order: all but those passed over."""
        return tuple(n for n in self.fields if n != SKIPPED_FIELD)

    @property
    def clock(self) -> str | None:
        """The field of TIME_FIELDS that times the rows, if the report carries one."""
        return next((n for n in self.named if n in TIME_FIELDS), None)

    @property
    def columns(self) -> tuple[str, ...]:
        """The sensors' columns a row holds after its time."""
        return tuple(n for n in self.named if n not in TIME_FIELDS)

    @property
    def text(self) -> str:
        """The layout as `parse` reads it (its offset past the id is `parse`'s own)."""
        names = {code: name for name, code in FIELD_TYPES.items()}
        big = "be" if self.field_format[0] == ">" else ""
        own = self.types or ("",) * len(self.fields)
        fields = [f"{n}={names[c]}" if c else n for n, c in zip(self.fields, own, strict=True)]
        return f"{self.report_id}:{names[self.field_format[1:]]}{big}:{','.join(fields)}"

    @property
    def _struct(self) -> str:
        """The struct format of the fields, those passed over as pad bytes."""
        return self.field_format[0] + "".join(
            f"{struct.calcsize(code)}x" if name == SKIPPED_FIELD else code
            for name, code in zip(self.fields, self.codes, strict=True)
        )

    @property
    def length(self) -> int:
        """The bytes a report of this layout holds, up to its last field."""
        return self.offset + struct.calcsize(self._struct)

    def unpack(self, report: bytes) -> tuple[float, ...] | None:
        """The fields of a report with this layout's id, or None for another report."""
        if self.report_id and (not report or report[0] != self.report_id):
            return None
        if len(report) < self.length:
            return None
        values = tuple(
            float(v) for v in struct.unpack(self._struct, report[self.offset : self.length])
        )
        return values if all(math.isfinite(v) for v in values) else None  # a float's NaN

    def mismatch(self, report: bytes) -> str:
        """How a report this layout skips differs from it."""
        if self.report_id and report[0] != self.report_id:
            return f"report id {report[0]}, where the layout reads id {self.report_id}"
        if len(report) < self.length:
            return f"{len(report)} bytes, where the layout reads {self.length}"
        return "a field that is not a finite number"


BRIDGE_LAYOUT = ReportLayout()


class HidDevice(Protocol):
    """What the driver needs of cython-hidapi's `hid.device`."""

    def open(self, vendor_id: int, product_id: int) -> None: ...

    def open_path(self, path: bytes) -> None: ...

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class HidInfo:
    """A USB-HID interface as hidapi lists it."""

    vendor_id: int
    product_id: int
    path: str
    description: str  # its manufacturer's and product's names, where it gives them


def hid_devices() -> list[HidInfo]:
    """The USB-HID interfaces hidapi sees, by path; none where its library cannot load."""
    try:
        import hid

        found = hid.enumerate()
    except (ImportError, OSError):
        return []
    devices = [
        HidInfo(
            int(info["vendor_id"]),
            int(info["product_id"]),
            info["path"].decode(errors="replace")
            if isinstance(info["path"], bytes)
            else str(info["path"]),
            " ".join(
                name
                for name in (info.get("manufacturer_string"), info.get("product_string"))
                if name
            ),
        )
        for info in found
    ]
    return sorted(devices, key=lambda device: device.path)


def hidapi_device() -> HidDevice:
    import hid  # imported on use: the serial drivers need no libhidapi

    device: HidDevice = hid.device()
    return device


class UsbHid:
    """Rows from HID input reports of `layout`, timed by its clock field where it has one,
    else on arrival."""

    def __init__(
        self,
        vendor_id: int | None = None,
        product_id: int | None = None,
        path: bytes | None = None,
        layout: ReportLayout = BRIDGE_LAYOUT,
        rate_hz: float = 100.0,
        device_factory: Callable[[], HidDevice] = hidapi_device,
        clock: Callable[[], float] = time.monotonic,
        counts_per_unit: Mapping[str, float] | None = None,
    ) -> None:
        self.name = path.decode(errors="replace") if path else f"{vendor_id:04x}:{product_id:04x}"
        self._layout = layout
        self._counts_per_unit = dict(counts_per_unit or {})  # a bridge's own, not the chip's
        self.columns = ("t_s", *layout.columns)
        self.rate_hz = rate_hz
        self._clock = clock
        self.skipped = 0
        self.last_skip = ""
        self._device_clock = DeviceClock(layout)
        self._device = device_factory()
        try:
            if path is not None:
                self._device.open_path(path)
            elif vendor_id is not None and product_id is not None:
                self._device.open(vendor_id, product_id)
            else:
                raise ValueError("give a path or a vendor and product id")
        except OSError as error:
            raise PortError(
                f"cannot open the HID device {self.name} ({error}): check that it is plugged in "
                "and that you may read it (a udev rule for hidraw)"
            ) from None
        self._t0 = clock()

    def device(self) -> dict[str, Any]:
        layout = self._layout
        return {
            "driver": "usb-hid",
            "port": self.name,
            "report": {
                "id": layout.report_id,
                "offset": layout.offset,
                "fields": list(layout.fields),
                "field_format": layout.field_format,
                "layout": layout.text,  # as --hid-report gives it, each field's own type said
            },
            **({"counts_per_unit": self._counts_per_unit} if self._counts_per_unit else {}),
        }

    def read(self, timeout_s: float) -> NDArray[np.float64]:
        deadline = self._clock() + timeout_s
        rows: list[list[float]] = []
        while True:
            # never 0: cython-hidapi's read(n, 0) waits for a report forever, and a device gone
            # quiet would hold the capture past any stop
            left_ms = max(1, int((deadline - self._clock()) * 1000))
            try:
                report = self._device.read(max(REPORT_BYTES, self._layout.length), left_ms)
            except OSError as error:
                raise PortError(
                    f"the HID device {self.name} went away ({error}): reconnect it"
                ) from None
            if report:
                values = self._layout.unpack(bytes(report))
                timed = None if values is None else self._device_clock.split(values)
                if values is None:
                    self.skipped += 1  # another report, or a short one
                    self.last_skip = self._layout.mismatch(bytes(report))
                elif timed is None:
                    self.skipped += 1
                    self.last_skip = f"its {self._layout.clock} went back"
                else:
                    t_s, readings = timed
                    rows.append([self._clock() - self._t0 if t_s is None else t_s, *readings])
            if not report or self._clock() >= deadline:
                break
        return np.asarray(rows, dtype=np.float64).reshape(-1, len(self.columns))

    def close(self) -> None:
        self._device.close()


class DeviceClock:
    """The time of a layout's reports by the bridge's own clock field, from its first report's;
    an unsigned counter that wraps round to 0 (a uint16 of ms does each 65.5 s) is unwrapped."""

    def __init__(self, layout: ReportLayout) -> None:
        clock = layout.clock
        self._at = None if clock is None else layout.named.index(clock)
        self._seconds = TIME_FIELDS.get(clock or "", 1.0)
        code = "" if clock is None else layout.codes[layout.fields.index(clock)]
        self._modulus = 2 ** (8 * struct.calcsize(code)) if code in UNSIGNED else None
        self._first: float | None = None
        self._last = 0.0
        self._wrapped = 0

    def split(self, values: tuple[float, ...]) -> tuple[float | None, tuple[float, ...]] | None:
        """One report's `values` (of `layout.named`) as its seconds since the first report,
        or None where the layout has no clock (the rows are then timed on arrival), and its
        readings (of `layout.columns`). None for a report whose clock went back, where it is
        no counter that wraps: a report out of order, or a bridge restarted."""
        if self._at is None:
            return None, values
        ticks = values[self._at]
        if self._first is None:
            self._first = ticks
        elif ticks < self._last:
            if self._modulus is None:
                return None
            self._wrapped += self._modulus
        self._last = ticks
        readings = values[: self._at] + values[self._at + 1 :]
        return (ticks + self._wrapped - self._first) * self._seconds, readings
