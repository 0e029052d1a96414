"""data.cache: one build per entry under parallel callers, whole files, no trace of a failure."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from data.cache import cached_arrays


def _slow_build(calls: list[int], value: int):
    def build():
        calls.append(value)
        time.sleep(0.3)  # long enough for the other caller to arrive while this one builds
        return {"x": np.arange(5, dtype=np.float32) * value, "n": np.array(value)}

    return build


def test_parallel_callers_build_an_entry_once_and_read_the_same_arrays(tmp_path):
    # flock locks belong to an open file description, so two threads that each open the lock
    # file exclude each other exactly as two processes (two `ablate` workers) do.
    path = tmp_path / "entry.npz"
    calls: list[int] = []
    got: dict[int, dict] = {}

    def caller(i: int) -> None:
        got[i] = cached_arrays(path, _slow_build(calls, i + 1))

    threads = [threading.Thread(target=caller, args=(i,)) for i in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(calls) == 1
    first = calls[0]
    for arrays in got.values():
        assert arrays["x"].dtype == np.float32
        np.testing.assert_array_equal(arrays["x"], np.arange(5) * first)
        assert int(arrays["n"]) == first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["entry.npz", "entry.npz.lock"]


def test_a_found_entry_is_read_not_built(tmp_path):
    path = tmp_path / "entry.npz"
    calls: list[int] = []
    built = cached_arrays(path, _slow_build(calls, 2), compressed=True)
    again = cached_arrays(path, _slow_build(calls, 7), compressed=True)
    assert calls == [2]
    np.testing.assert_array_equal(built["x"], again["x"])


def test_a_failed_build_leaves_no_entry_and_frees_the_lock(tmp_path):
    path = tmp_path / "entry.npz"

    def broken():
        raise RuntimeError("build failed")

    with pytest.raises(RuntimeError, match="build failed"):
        cached_arrays(path, broken)
    assert not path.exists()
    assert not list(tmp_path.glob("*.tmp.npz"))
    calls: list[int] = []
    assert int(cached_arrays(path, _slow_build(calls, 3))["n"]) == 3  # the lock was released


def test_without_the_cache_nothing_touches_the_disk(tmp_path):
    path = tmp_path / "sub" / "entry.npz"
    calls: list[int] = []
    arrays = cached_arrays(path, _slow_build(calls, 4), use_cache=False)
    assert int(arrays["n"]) == 4 and calls == [4]
    assert not (tmp_path / "sub").exists()


def test_a_torn_entry_is_built_again(tmp_path, capsys):
    path = tmp_path / "entry.npz"
    path.write_bytes(b"PK\x03\x04 not a whole zip file")
    calls: list[int] = []
    assert int(cached_arrays(path, _slow_build(calls, 5))["n"]) == 5 and calls == [5]
    assert "cache: rebuilding" in capsys.readouterr().err
    assert int(cached_arrays(path, _slow_build(calls, 6))["n"]) == 5  # whole now: read
