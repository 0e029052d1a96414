"""The `--config NAME=key=value,key=value` argument of the benchmarks that compare configs."""

from __future__ import annotations


def parse_configs(items: list[str]) -> dict[str, dict[str, str]]:
    """NAME=key=value,key=value items as {NAME: {key: value}}; a bare NAME= is the defaults.

    >>> parse_configs(["default=", "auto=model.size=auto,seed=1"])
    {'default': {}, 'auto': {'model.size': 'auto', 'seed': '1'}}
    """
    out: dict[str, dict[str, str]] = {}
    for item in items:
        name, sep, rest = item.partition("=")
        if not name or not sep:
            raise SystemExit(f"--config {item!r}: expected NAME=key=value,... (or NAME=)")
        pairs = [kv for kv in rest.split(",") if kv]
        if any("=" not in kv for kv in pairs):
            raise SystemExit(f"--config {item!r}: every override is key=value")
        out[name] = dict(kv.split("=", 1) for kv in pairs)
    return out
