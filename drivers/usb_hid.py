"""USB-HID reports as a `Source`, for boards that bridge a BNO055 to USB through a microcontroller.

There is no standard BNO055 report, so the layout is declared: a report id, the offset of the
first field, the fields in order, and their type. The default (`BRIDGE_LAYOUT`) is what a bridge
sketch sends most simply: report id 1, then the chip's nine data registers as they are, int16
little-endian accel, mag, gyro X, Y, Z, in the chip's counts (1 mg, 1/16 uT, 1/16 dps).
"""

import struct
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from tumblecal.drivers.source import NINE_AXES, PortError

REPORT_BYTES = 64


@dataclass(frozen=True)
class ReportLayout:
    """Where the samples sit in an input report."""

    report_id: int = 1
    offset: int = 1  # first field, counted from the report id byte
    fields: tuple[str, ...] = NINE_AXES
    field_format: str = "<h"  # struct format of one field: int16 little-endian

    def unpack(self, report: bytes) -> tuple[float, ...] | None:
        """The fields of a report with this layout's id, or None for another report."""
        size = struct.calcsize(self.field_format)
        if not report or report[0] != self.report_id:
            return None
        end = self.offset + size * len(self.fields)
        if len(report) < end:
            return None
        code = self.field_format[0] + self.field_format[1:] * len(self.fields)
        return tuple(float(v) for v in struct.unpack(code, bytes(report[self.offset : end])))


BRIDGE_LAYOUT = ReportLayout()


class HidDevice(Protocol):
    """What the driver needs of cython-hidapi's `hid.device`."""

    def open(self, vendor_id: int, product_id: int) -> None: ...

    def open_path(self, path: bytes) -> None: ...

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]: ...

    def close(self) -> None: ...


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
        self.columns = ("t_s", *layout.fields)
        self.rate_hz = rate_hz
        self._clock = clock
        self.skipped = 0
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
                report = self._device.read(REPORT_BYTES, left_ms)
            except OSError as error:
                raise PortError(
                    f"the HID device {self.name} went away ({error}): reconnect it"
                ) from None
            if report:
                values = self._layout.unpack(bytes(report))
                if values is None:
                    self.skipped += 1  # another report, or a short one
                else:
                    rows.append([self._clock() - self._t0, *values])
            if not report or self._clock() >= deadline:
                break
        return np.asarray(rows, dtype=np.float64).reshape(-1, len(self.columns))

    def close(self) -> None:
        self._device.close()
