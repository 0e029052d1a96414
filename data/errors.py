"""The data layer's one error type (a ValueError: the CLIs turn it into a one-line exit 2)."""

from __future__ import annotations

__all__ = ["FormatError"]


class FormatError(ValueError):
    """A dataset folder or file is missing, malformed or cannot hold the data asked of it."""
