"""What the command-line tools share: one-line user errors and output to a pipe that may close.

A user error (a bad key, a missing file, an `--out` that cannot be made) is one line on stderr
and exit status 2; a bug is not caught, so it shows its traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import NoReturn

__all__ = ["USER_ERROR", "UsageError", "OneLineParser", "user_error", "write_stdout"]

USER_ERROR = 2


def user_error(prog: str, message: object) -> int:
    """Print `prog: error: message` as one line on stderr; return the exit status 2."""
    print(f"{prog}: error: {' '.join(str(message).split())}", file=sys.stderr)
    return USER_ERROR


def write_stdout(text: str) -> bool:
    """Print `text` on stdout; False (and stdout silenced) when the reader closed the pipe
    (`recon-eval ... | head -c 10`), so that the interpreter's last flush does not fail too."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):  # stdout without a file descriptor (captured in a test)
            pass
        return False
    return True


class UsageError(Exception):
    """A command line that argparse rejects (raised instead of argparse's two-line exit)."""


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors raise UsageError: the tool prints one line and exits 2."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)
