"""Why a session cannot be read or written: one error class per cause."""

import errno
from pathlib import Path

from tumblecal.algorithms.errors import CalibrationError


class SessionError(CalibrationError):
    """A session that cannot be read or written as asked."""


class UnsafeSessionIdError(SessionError):
    """A session id or label with characters that could leave the sessions directory."""


class ManifestError(SessionError):
    """A session.json that is not a valid manifest."""


class FormatVersionError(ManifestError):
    """A file written by a newer tumblecal."""


class UnknownStepError(SessionError):
    """A step name tumblecal does not know."""


class RawFileError(SessionError):
    """A raw file with a row that is not data."""


class MissingRawFileError(SessionError):
    """A step's raw file that is not there: its rows are gone unless a copy is."""


class HashMismatchError(SessionError):
    """A completed raw file that changed after capture."""


class StorageError(SessionError):
    """The disk refused a write: full, read-only, or gone."""


class BeingRecordedError(SessionError):
    """A step another process is recording right now."""


def storage_error(
    path: Path, error: OSError, elsewhere: str = "use another sessions folder"
) -> StorageError:
    """What the disk refused, and what to do: free space, or write `elsewhere`."""
    if error.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        advice = f"free space on its disk, or {elsewhere}"
    elif error.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        advice = f"it may not be written here: {elsewhere}"
    else:
        advice = f"check the disk, or {elsewhere}"
    return StorageError(f"{path}: cannot be written ({error.strerror}): {advice}")


def being_recorded_error(session_id: str, step: str) -> BeingRecordedError:
    return BeingRecordedError(
        f"{step} in {session_id} is being recorded by another tumblecal right now: let that "
        "capture end (or stop it), or record into another session"
    )
