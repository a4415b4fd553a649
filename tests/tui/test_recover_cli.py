"""`tumblecal recover` as a user meets it: a damaged or lost session.json, named and mended."""

import json
import shutil
from pathlib import Path

import pytest

from tests.conftest import run_cli, tumble_only_session


@pytest.fixture(scope="module")
def fitted(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("sessions")
    tumble_only_session(folder, "bench")
    return folder


def copied(fitted: Path, tmp_path: Path) -> tuple[Path, tuple[str, ...]]:
    """A copy of the fitted session to damage, and the flags that find it."""
    shutil.copytree(fitted, tmp_path / "sessions")
    (path,) = (tmp_path / "sessions").iterdir()
    return path, ("--sessions-dir", str(tmp_path / "sessions"))


def test_a_damaged_manifest_is_named_with_its_remedy_and_recovered(fitted, tmp_path) -> None:
    path, where = copied(fitted, tmp_path)
    manifest = path / "session.json"
    before = json.loads(manifest.read_text())
    manifest.write_bytes(manifest.read_bytes()[:200])  # cut short by a sync tool

    checked = run_cli("check", "bench", *where)
    assert checked.returncode == 1
    (line,) = checked.stderr.splitlines()
    assert "not valid JSON" in line
    assert f"tumblecal recover {path}" in line
    listed = run_cli("sessions", *where)
    assert "unreadable" in listed.stdout
    assert "tumblecal recover" in listed.stdout

    recovered = run_cli("recover", "bench", *where)

    assert recovered.returncode == 0, recovered.stderr
    assert recovered.stdout.startswith(f"rebuilt {path.name}'s manifest from its files: 1 step")
    assert "tumble: complete, as revision 0001 recorded it" in recovered.stdout
    assert json.loads(manifest.read_text())["steps"] == before["steps"]
    checked = run_cli("check", "bench", *where)
    assert checked.returncode == 0
    assert "note: this manifest was rebuilt by `tumblecal recover` at " in checked.stdout
    assert run_cli("replay", "bench", *where).returncode == 0
    again = run_cli("recover", "bench", *where)
    assert again.returncode == 1
    assert again.stderr.count("\n") == 1
    assert "nothing to recover" in again.stderr


def test_a_lost_manifest_is_listed_and_recovered_by_id(fitted, tmp_path) -> None:
    path, where = copied(fitted, tmp_path)
    (path / "session.json").unlink()

    listed = run_cli("sessions", *where)
    assert path.name in listed.stdout
    assert "session.json is gone" in listed.stdout
    beside = run_cli("recover", path.name, cwd=path.parent)  # from where it lies, by its name
    assert beside.returncode == 1
    assert f"the folder {path.name} here holds no session.json: give it as ./" in beside.stderr
    checked = run_cli("check", f"./{path.name}", cwd=path.parent)
    assert f"`tumblecal recover ./{path.name}` rebuilds the manifest" in checked.stderr
    recovered = run_cli("recover", path.name, "--json", *where)

    assert recovered.returncode == 0, recovered.stderr
    rebuilt = json.loads(recovered.stdout)  # for scripts: one object
    assert rebuilt["id"] == path.name
    assert rebuilt["kept_as"] is None
    assert rebuilt["steps"] == {"tumble": "complete"}
    assert rebuilt["revisions"] == ["0001"]
    assert "notes: they were in the manifest alone, so there are none now" in rebuilt["findings"]
    assert run_cli("check", path.name, *where).returncode == 0


def test_recover_of_no_session_is_one_line(tmp_path) -> None:
    result = run_cli("recover", str(tmp_path / "nowhere"))
    assert result.returncode == 1
    assert result.stderr.startswith("tumblecal: error: ")
    assert result.stderr.count("\n") == 1


def test_a_recovery_the_disk_refuses_rewrites_nothing(fitted, tmp_path) -> None:
    """Files past 1 kB refused (RLIMIT_FSIZE, as a full disk refuses them)."""
    path, _ = copied(fitted, tmp_path)
    manifest = path / "session.json"
    damaged = manifest.read_bytes()[:-40]
    manifest.write_bytes(damaged)

    refused = run_cli("recover", str(path), file_limit=1000)
    assert refused.returncode == 1
    assert refused.stderr.count("\n") == 1
    assert "cannot be written (File too large)" in refused.stderr
    assert manifest.read_bytes() == damaged
    (original,) = fitted.iterdir()
    assert sorted(p.name for p in path.iterdir()) == sorted(p.name for p in original.iterdir())
