"""The app's screens at 80x24, as SVG snapshots (`pytest --snapshot-update` after a deliberate
change to the layout)."""

from tumblecal.drivers.simulator import SimulatedBNO055
from tumblecal.tui.app import TumblecalApp
from tumblecal.tui.step_guide import GUIDES


def app(tmp_path) -> TumblecalApp:
    return TumblecalApp(
        lambda step, _stop: SimulatedBNO055(step=step),
        tmp_path,
        source_name="simulated BNO055 (seed 0)",
    )


def test_home_screen(snap_compare, tmp_path) -> None:
    assert snap_compare(app(tmp_path), terminal_size=(80, 24))


def test_tumble_screen_before_recording(snap_compare, tmp_path) -> None:
    presses = ["down"] * list(GUIDES).index("tumble") + ["enter"]
    assert snap_compare(app(tmp_path), terminal_size=(80, 24), press=presses)


def test_gyro_scale_screen_before_recording(snap_compare, tmp_path) -> None:
    presses = ["down"] * list(GUIDES).index("gyro-scale") + ["enter"]
    assert snap_compare(app(tmp_path), terminal_size=(80, 24), press=presses)


def test_ellipse_screen_before_recording(snap_compare, tmp_path) -> None:
    assert snap_compare(app(tmp_path), terminal_size=(80, 24), press=["enter"])
