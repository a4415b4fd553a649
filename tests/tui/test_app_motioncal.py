"""The app as MotionCal: a tumble recorded from a board running its calibration sketch (emulated
on a pty, read through pyserial), fitted, and sent back with `s`, driven by keys."""

import asyncio

import numpy as np

from tests.tui.test_app import notifications, open_step, status, until
from tumblecal.algorithms.motioncal import LIBRARIES
from tumblecal.algorithms.simulate import simulate_session
from tumblecal.drivers.motioncal_sketch import (
    CalibrationSketch,
    PtyCalibrationSketch,
    sketch_readings,
)
from tumblecal.drivers.serial_lines import SerialLines
from tumblecal.drivers.source import NINE_AXES
from tumblecal.tui.app import TumblecalApp
from tumblecal.tui.state import BoardPort


def footer_actions(app) -> set[str]:
    """The actions the footer offers: the screen's bindings shown, less those its
    check_action hides (the footer's own rule)."""
    bindings = app.screen.active_bindings.values()
    return {active.binding.action for active in bindings if active.binding.show}


def test_s_sends_the_tumbles_fit_to_the_board_it_was_recorded_from(tmp_path) -> None:
    steps, truth, _ = simulate_session(1, every_axis=True)
    tumble = steps["tumble"]
    counts = tumble.data[:, [tumble.columns.index(name) for name in NINE_AXES]]
    with PtyCalibrationSketch(CalibrationSketch(sketch_readings(counts))) as board:

        async def drive() -> None:
            app = TumblecalApp(
                lambda step, stop: SerialLines(board.path, stop=stop),
                tmp_path,
                board=BoardPort(board.path, 115200, LIBRARIES["adafruit"]),
            )
            async with app.run_test(size=(80, 24)) as pilot:
                await open_step(pilot, "tumble")
                screen = app.screen
                assert "send" not in footer_actions(app)  # nothing recorded from it yet
                await pilot.press("space")
                await until(pilot, lambda: screen.samples > 1500, timeout_s=40)
                notes = notifications(app)
                await pilot.press("s")  # while recording: said, not sent
                await until(pilot, lambda: any("stop the recording" in n for n in notes))
                await pilot.press("space")
                await until(pilot, lambda: "samples recorded" in status(app))
                # in the footer, once the board was recorded from
                await until(pilot, lambda: "send" in footer_actions(app))
                await pilot.press("s")
                await until(pilot, lambda: any("fit first (f)" in n for n in notes))
                await pilot.press("f")
                await until(pilot, lambda: "fitted" in status(app), timeout_s=40)
                await pilot.press("s")
                await until(pilot, lambda: "sent to" in status(app), timeout_s=20)
                assert "the board prints it back, and saved it" in status(app)

        asyncio.run(drive())
        saved = board.sketch.saved
    assert saved is not None
    # the holds' gyroscope bias, subtracted in rad/s by Adafruit's library
    bias_rps = np.radians(truth["sensors"]["gyro"]["bias_dps"])
    np.testing.assert_allclose(saved.gyro_zerorate, bias_rps, atol=0.002)
    assert np.linalg.norm(saved.mag_hardiron_ut) > 1  # the simulated offset, not a blank board's
