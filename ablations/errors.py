"""The one exception class for bad input from the user (an option, a file, a folder).

`ablate` prints a `UsageError` as one line and exits 2; anything else that escapes is a bug and
keeps its traceback. Raise it only where the cause is the user's input and the message says
which option, file or value is wrong and how to fix it.
"""

from __future__ import annotations

__all__ = ["UsageError"]


class UsageError(ValueError):
    """Bad input from the user: `ablate` exits 2 with this message, without a traceback."""
