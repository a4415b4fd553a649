"""A fault in tumblecal itself, said in one line the same way by a command and by the app."""

import os

DEBUG_VARIABLE = "TUMBLECAL_DEBUG"


def debugging() -> bool:
    """Whether the user asked for a fault's traceback instead of its line."""
    return bool(os.environ.get(DEBUG_VARIABLE))


def fault_text(error: Exception) -> str:
    return (
        f"internal error: {type(error).__name__}: {error} (this is a bug: run again with "
        f"{DEBUG_VARIABLE}=1 and report the traceback)"
    )
