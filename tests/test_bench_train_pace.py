"""bench/train_pace.py: configs trained in turns, each with its own figures and the ratios."""

import pytest

from bench._configs import parse_configs
from bench.train_pace import race


def test_configs_take_turns_and_each_gets_its_own_figures(tiny_sphere):
    # the figures' bookkeeping is under test, not speed: few rays, a coarse occupancy grid
    small = {"train.rays_per_batch": 256, "sampling.grid_resolution": 32}
    configs = {"default": small, "auto": {**small, "model.size": "auto"},
               "small": {**small, "encoding.levels": 4}}  # fmt: skip
    out = race(configs, tiny_sphere, steps=6, block=4, seed=0)
    assert out["steps"] == 6 and out["block"] == 4
    for name in configs:
        fig = out[name]
        assert fig["train_s"] > 0 and len(fig["quarters_s"]) == 4
        assert fig["train_s"] == pytest.approx(sum(fig["quarters_s"]), abs=0.05)
    assert out["default"]["vs_default"]["train_s"] == 1.0
    assert out["default"]["chosen"] is None and out["auto"]["chosen"]  # auto says what it chose
    assert out["small"]["params"] < out["default"]["params"]
    ratio = out["small"]["vs_default"]["params"]
    assert ratio == pytest.approx(out["small"]["params"] / out["default"]["params"], abs=1e-4)


def test_a_malformed_config_is_a_one_line_error():
    assert parse_configs(["a=", "b=x=1,y=2"]) == {"a": {}, "b": {"x": "1", "y": "2"}}
    with pytest.raises(SystemExit, match="expected NAME=key=value"):
        parse_configs(["auto"])
    with pytest.raises(SystemExit, match="every override is key=value"):
        parse_configs(["auto=model.size"])
