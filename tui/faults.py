"""A fault in tumblecal itself, said in one line the same way by a command and by the app."""

import os

DEBUG_VARIABLE = "TUMBLECAL_DEBUG"


def fault_text(error: Exception) -> str:
    """The line a fault is said in; where the user asked for its traceback instead (set
    TUMBLECAL_DEBUG), `error` is raised again, with it."""
    if os.environ.get(DEBUG_VARIABLE):
        raise error
    return (
        f"internal error: {type(error).__name__}: {error} (this is a bug: run again with "
        f"{DEBUG_VARIABLE}=1 and report the traceback)"
    )
