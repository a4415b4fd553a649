"""Whole-file writes and checked reads: manifests, fits, calibration files and revisions' sums."""

import errno
import json
import os
import re
import secrets
import shutil
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, TextIO

from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match

from tumblecal.algorithms.session.errors import FormatVersionError, ManifestError, storage_error

FORMAT_VERSION = 1
MAX_MANIFEST_BYTES = 1024 * 1024
SUMS_FILE = "SHA256SUMS"  # in each revision: its files' sha256, as `sha256sum` writes them
_SUMS_NAME = re.compile(r"(residuals/)?[a-z0-9-]+\.(json|csv)")


def atomic_write_text(
    path: Path, text: str, elsewhere: str = "use another sessions folder"
) -> None:
    """Write via a temporary file, fsync, rename and fsync the folder: all or nothing; a
    refusal says to free space or write `elsewhere`."""
    with atomic_writer(path, elsewhere) as handle:
        handle.write(text)


@contextmanager
def atomic_writer(path: Path, elsewhere: str = "use another sessions folder") -> Iterator[TextIO]:
    """A temporary file beside `path` to write a piece at a time, renamed over it (after an
    fsync, and the folder's) once the block ends: all or nothing. An exception in the block
    leaves the old file whole and no half copy; a refusal says to free space or write
    `elsewhere`."""
    temporary = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    try:
        with open(temporary, "w", encoding="utf-8") as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
        fsync_dir(path.parent)
    except OSError as error:  # a full disk: the old file stays whole, and no half copy lingers
        temporary.unlink(missing_ok=True)
        raise storage_error(path, error, elsewhere) from error
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def copy_aside(path: Path) -> Path:
    """Copy a damaged file to `<name>.damaged` beside it, never over an earlier copy (then
    `.damaged.1`, `.2`, ...), before anything rewrites it: the copy."""
    target = path.with_name(f"{path.name}.damaged")
    number = 1
    while target.exists():
        target = path.with_name(f"{path.name}.damaged.{number}")
        number += 1
    try:
        shutil.copy2(path, target)
    except OSError as error:  # a full disk: nothing is rewritten
        target.unlink(missing_ok=True)
        raise storage_error(target, error) from error
    fsync_dir(path.parent)
    return target


def fsync_dir(folder: Path) -> None:
    """Make a rename in `folder` durable. Some network and FUSE mounts cannot sync a folder
    (EINVAL); the rename has happened all the same, so that is no failure."""
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    except OSError as error:
        if error.errno not in (errno.EINVAL, errno.ENOTSUP):
            raise
    finally:
        os.close(descriptor)


def json_text(data: Any) -> str:
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def _no_constant(name: str) -> Any:
    """Python's json reads NaN and Infinity; JSON has no such numbers, and tumblecal never
    writes them."""
    raise ValueError(f"{name} is not a JSON number")


def read_json_file(path: Path, what: str, max_bytes: int = MAX_MANIFEST_BYTES) -> dict[str, Any]:
    """A JSON object from `path`, refusing oversized or malformed files with a clear message."""
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ManifestError(f"{path}: no such file (looked for a {what})") from None
    if size > max_bytes:
        raise ManifestError(
            f"{path}: {size} bytes is too large for a {what} (at most {max_bytes}); "
            "it is not one tumblecal wrote"
        )
    try:
        data = json.loads(path.read_bytes().decode("utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError) as error:  # JSONDecodeError is a ValueError
        raise ManifestError(
            f"{path}: not valid JSON ({error}): is this the {what}? If so, restore it from a copy"
        ) from None
    if not isinstance(data, dict):
        raise ManifestError(f"{path}: a {what} must be a JSON object")
    return data


def check_format(data: Mapping[str, Any], expected: str, path: Path) -> int:
    """The file's format version, or raise if it is another format or a newer version."""
    if data.get("format") != expected:
        raise ManifestError(
            f"{path}: not a {expected} file (its format is {data.get('format')!r}); check the path"
        )
    version = data.get("format_version")
    if not isinstance(version, int) or version < 0:
        raise ManifestError(f"{path}: format_version must be a whole number, got {version!r}")
    if version > FORMAT_VERSION:
        raise FormatVersionError(
            f"{path}: {expected} format version {version} is newer than this tumblecal reads "
            f"(version {FORMAT_VERSION}); upgrade tumblecal"
        )
    return version


@cache
def calibration_schema() -> Draft202012Validator:
    """The calibration file's JSON Schema, shipped in the package beside this module."""
    text = resources.files("tumblecal.algorithms").joinpath("calibration.schema.json").read_text()
    return Draft202012Validator(json.loads(text))


def read_calibration_file(path: Path) -> dict[str, Any]:
    """A calibration file, checked against its schema: a hand edit that broke its shape is said
    here, where the file is named, not as a failure wherever A or b is used."""
    data = read_json_file(Path(path), "calibration file", max_bytes=16 * MAX_MANIFEST_BYTES)
    check_format(data, "tumblecal-calibration", Path(path))
    problem = schema_problem(data)
    if problem is not None:
        raise ManifestError(
            f"{path}: not a valid calibration file ({problem}); export it again with "
            "`tumblecal export`"
        )
    return data


def schema_problem(calibration: Mapping[str, Any]) -> str | None:
    """Where a calibration breaks its schema, and how; None when it is valid."""
    error = best_match(calibration_schema().iter_errors(calibration))
    if error is None:
        return None
    where = "/".join(str(part) for part in error.absolute_path) or "the top level"
    return f"{where}: {error.message}"


def read_sums(path: Path) -> dict[str, str]:
    """`sha256sum`'s lines, `<64 hex>  <name>`, as name -> digest; names stay in their folder."""
    sums = {}
    for number, line in enumerate(path.read_bytes().decode("utf-8").splitlines(), start=1):
        digest, _, name = line.partition("  ")
        if not re.fullmatch(r"[0-9a-f]{64}", digest) or not _SUMS_NAME.fullmatch(name):
            raise ValueError(f"line {number}: {line[:40]!r}")
        sums[name] = digest
    return sums
