"""What the command-line tools share: one-line user errors and output to a pipe that may close.

A user error (a bad key, a missing file, an `--out` that cannot be made) is one line on stderr
and exit status 2; a bug is not caught, so it shows its traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import NoReturn

__all__ = ["USER_ERROR", "UsageError", "OneLineParser", "user_error", "write_stdout"]
__all__ += ["out_dir_problem"]

USER_ERROR = 2


def user_error(prog: str, message: object) -> int:
    """Print `prog: error: message` as one line on stderr; return the exit status 2."""
    print(f"{prog}: error: {' '.join(str(message).split())}", file=sys.stderr)
    return USER_ERROR


def write_stdout(text: str) -> bool:
    """Print `text` on stdout; False when the reader closed the pipe (`recon-eval ... | head
    -c 10`). stdout then points to /dev/null, so that the interpreter's last flush does not
    fail a second time with a traceback."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        _silence_stdout()
        return False
    return True


def _silence_stdout() -> None:
    fileno = getattr(sys.stdout, "fileno", None)
    try:
        fd = fileno() if fileno is not None else None
    except (OSError, ValueError):  # a stream without a descriptor (captured in a test)
        fd = None
    if fd is None:
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)


class UsageError(Exception):
    """A command line that argparse rejects (raised instead of argparse's two-line exit)."""


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors raise UsageError: the tool prints one line and exits 2."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def out_dir_problem(path: str | os.PathLike) -> str:
    """Why `path` cannot become an output folder ("" when it can): it exists and is not a
    folder, or its nearest existing ancestor is not a writable folder. Nothing is created."""
    out = Path(path).expanduser()
    if out.exists() and not out.is_dir():
        return f"{path}: exists and is not a folder"
    here = out.absolute()
    while not here.exists():
        here = here.parent
    if not here.is_dir():
        return f"{path}: cannot create the folder ({here} is not a folder)"
    if not os.access(here, os.W_OK | os.X_OK):
        return f"{path}: cannot write in {here}"
    return ""
