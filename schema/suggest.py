"""The one did-you-mean of the project: close matches of a mistyped key, value or name."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = ["did_you_mean"]


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """' Did you mean 'a', 'b'?' for up to three close matches of `word`, or '' when none is.

    >>> did_you_mean("sdf.gradiant", ["sdf.gradient", "sdf.levels"])
    " Did you mean 'sdf.gradient'?"
    """
    unique = list(dict.fromkeys(str(c) for c in choices))
    close = difflib.get_close_matches(str(word), unique, n=3, cutoff=0.5)
    return f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
