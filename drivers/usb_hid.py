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


@dataclass(frozen=True)
class ReportLayout:
    """Where the samples sit in an input report."""

    report_id: int = 1  # 0: the device numbers no reports, and its fields start the report
    offset: int = 1  # first field, counted from the report id byte
    fields: tuple[str, ...] = NINE_AXES  # SKIPPED_FIELD where one is passed over
    field_format: str = "<h"  # struct format of one field: int16 little-endian

    @classmethod
    def parse(cls, text: str) -> "ReportLayout":
        """A layout from `ID:TYPE:FIELDS`, e.g. `3:float32:ax,ay,az,_,mx,my,mz`: the report id
        (0 where the device numbers none), a type of FIELD_TYPES, and the fields in order, of
        NINE_AXES or SKIPPED_FIELD. ValueError says what is wrong with it."""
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
        fields = tuple(name.strip() for name in field_text.split(","))
        unknown = [n for n in fields if n not in (*NINE_AXES, SKIPPED_FIELD)]
        if unknown:
            raise ValueError(
                f"field {unknown[0]!r}: name each of {', '.join(NINE_AXES)}, or "
                f"{SKIPPED_FIELD} for one passed over"
            )
        named = [n for n in fields if n != SKIPPED_FIELD]
        repeated = sorted({n for n in named if named.count(n) > 1})
        if repeated:
            raise ValueError(f"field {repeated[0]} is named twice")
        if not any(all(axis in named for axis in axes) for axes in SENSOR_AXES):
            raise ValueError(
                "the fields hold no sensor's three axes (ax,ay,az, mx,my,mz or gx,gy,gz)"
            )
        return cls(report_id, 1 if report_id else 0, fields, (">" if big else "<") + code)

    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(n for n in self.fields if n != SKIPPED_FIELD)

    @property
    def text(self) -> str:
        """The layout as `parse` reads it (its offset past the id is `parse`'s own)."""
        name = {code: name for name, code in FIELD_TYPES.items()}[self.field_format[1:]]
        big = "be" if self.field_format[0] == ">" else ""
        return f"{self.report_id}:{name}{big}:{','.join(self.fields)}"

    @property
    def length(self) -> int:
        """The bytes a report of this layout holds, up to its last field."""
        return self.offset + struct.calcsize(self.field_format) * len(self.fields)

    def unpack(self, report: bytes) -> tuple[float, ...] | None:
        """The fields of a report with this layout's id, or None for another report."""
        if self.report_id and (not report or report[0] != self.report_id):
            return None
        if len(report) < self.length:
            return None
        size = struct.calcsize(self.field_format)
        code = self.field_format[0] + "".join(
            f"{size}x" if n == SKIPPED_FIELD else self.field_format[1:] for n in self.fields
        )
        values = tuple(float(v) for v in struct.unpack(code, report[self.offset : self.length]))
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
    """Rows from HID input reports of `layout`, timed on arrival."""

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
                if values is None:
                    self.skipped += 1  # another report, or a short one
                    self.last_skip = self._layout.mismatch(bytes(report))
                else:
                    rows.append([self._clock() - self._t0, *values])
            if not report or self._clock() >= deadline:
                break
        return np.asarray(rows, dtype=np.float64).reshape(-1, len(self.columns))

    def close(self) -> None:
        self._device.close()
