"""The card's layout is what gets installed, and the layers import only downward."""

import ast
import importlib
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {
    "algorithms": "tumblecal.algorithms",
    "drivers": "tumblecal.drivers",
    "tui": "tumblecal.tui",
}
FORBIDDEN = {
    "algorithms": ("tumblecal.drivers", "tumblecal.tui", "textual", "serial", "hid"),
    "drivers": ("tumblecal.tui", "textual"),
}


def test_every_source_package_is_listed_and_importable() -> None:
    """A folder with an __init__.py that pyproject.toml does not list would not be installed."""
    folders = {
        ".".join([PACKAGES[path.relative_to(ROOT).parts[0]], *path.relative_to(ROOT).parts[1:-1]])
        for top in PACKAGES
        for path in (ROOT / top).rglob("__init__.py")
    }
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    listed = set(config["tool"]["setuptools"]["packages"])
    assert folders == listed
    for package in sorted(listed):
        module = importlib.import_module(package)
        assert module.__file__ is not None
        assert Path(module.__file__).resolve().parent.name == package.split(".")[-1] or (
            package.count(".") == 1
        )


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layers_import_only_downward(layer: str) -> None:
    for path in (ROOT / layer).rglob("*.py"):
        for name in _imports(path):
            for forbidden in FORBIDDEN[layer]:
                assert name != forbidden, f"{path.relative_to(ROOT)} imports {name}"
                assert not name.startswith(forbidden + "."), f"{path.relative_to(ROOT)}: {name}"


def test_no_pickle_anywhere() -> None:
    for top in PACKAGES:
        for path in (ROOT / top).rglob("*.py"):
            assert "pickle" not in _imports(path), path
            assert "allow_pickle=True" not in path.read_text(encoding="utf-8"), path


def test_the_command_starts_without_scipys_submodules_or_textual() -> None:
    """scipy's submodules (half a second of import) load where a fit or simulation first uses
    them, and textual where the app starts: `sessions`, `check` or `export` need neither."""
    loaded = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, tumblecal.tui.cli; print(' '.join(sys.modules))",
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    heavy = [
        name
        for name in loaded
        if name.split(".")[0] == "textual"
        or (name.startswith("scipy.") and not name.startswith(("scipy._", "scipy.version")))
    ]
    assert heavy == []
