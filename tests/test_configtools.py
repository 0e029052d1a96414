from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import pytest

from recon.configtools import (
    ConfigError,
    all_keys,
    apply_overrides,
    config_hash,
    field_help,
    from_dict,
    identity_dict,
    knob,
    to_dict,
)


@dataclass(frozen=True)
class Inner:
    gradient: Literal["analytic", "numerical"] = knob("numerical", "how normals are computed")
    eps_cells: float = knob(1.0, "finite-difference step in cells")
    levels: int = knob(16, "hash levels")


@dataclass(frozen=True)
class Outer:
    sdf: Inner = knob(Inner(), "the SDF")
    name: str = knob("x", "a name")
    flag: bool = knob(True, "a flag")
    res: tuple[int, ...] = knob((1, 2), "a tuple")
    opt: float | None = knob(None, "optional")


def test_apply_overrides_parses_strings_and_types():
    cfg = apply_overrides(Outer(), ["sdf.gradient=analytic", "sdf.eps_cells=0.5", "flag=false"])
    assert cfg.sdf.gradient == "analytic" and cfg.sdf.eps_cells == 0.5 and cfg.flag is False
    cfg = apply_overrides(Outer(), {"sdf.levels": 8, "res": [3, 4, 5], "opt": "2", "name": "007"})
    assert cfg.sdf.levels == 8 and cfg.res == (3, 4, 5) and cfg.opt == 2.0 and cfg.name == "007"
    assert Outer().sdf.levels == 16  # frozen: the default is untouched


def test_exponent_without_a_dot_is_a_number():
    # YAML 1.1 reads "1e-4" as a string; a float field must still take it (and a matrix's value)
    cfg = apply_overrides(Outer(), ["sdf.eps_cells=1e-4", "opt=5E-3"])
    assert cfg.sdf.eps_cells == 1e-4 and cfg.opt == 5e-3
    assert apply_overrides(Outer(), {"sdf.eps_cells": "2e1"}).sdf.eps_cells == 20.0


def test_unknown_key_gets_did_you_mean():
    with pytest.raises(
        ConfigError, match=r"unknown config key 'sdf\.gradiant'.*sdf\.gradient"
    ) as e:
        apply_overrides(Outer(), ["sdf.gradiant=analytic"])
    assert str(e.value).count("'sdf.gradient'") == 1  # each suggestion once


@pytest.mark.parametrize(
    "item, pattern",
    [
        ("sdf.gradient=symbolic", "not one of"),
        ("sdf.levels=1.5", "expected an integer"),
        ("flag=maybe", "expected true or false"),
        ("sdf.eps_cells=abc", "expected a number"),
        ("sdf=3", "is a section"),
        ("novalue", "key=value"),
    ],
)
def test_wrong_values_raise(item, pattern):
    with pytest.raises(ConfigError, match=pattern):
        apply_overrides(Outer(), [item])


def test_round_trip_hash_and_help():
    cfg = apply_overrides(Outer(), ["sdf.levels=4"])
    assert from_dict(Outer, to_dict(cfg)) == cfg
    assert config_hash(cfg) == config_hash(from_dict(Outer, to_dict(cfg)))
    assert config_hash(cfg) != config_hash(Outer())
    assert config_hash(cfg, "sphere", 0) != config_hash(cfg, "sphere", 1)
    assert set(all_keys(Outer)) == {
        "sdf.gradient",
        "sdf.eps_cells",
        "sdf.levels",
        "name",
        "flag",
        "res",
        "opt",
    }
    assert all(field_help(Outer).values())


@dataclass(frozen=True)
class InnerLater:
    """Inner after a knob was added whose neutral value reproduces the old behaviour."""

    gradient: Literal["analytic", "numerical"] = knob("numerical", "how normals are computed")
    eps_cells: float = knob(1.0, "finite-difference step in cells")
    levels: int = knob(16, "hash levels")
    taper: float = knob(0.0, "a knob added later", neutral=0.0)


@dataclass(frozen=True)
class OuterLater:
    sdf: InnerLater = knob(InnerLater(), "the SDF")
    name: str = knob("x", "a name")
    flag: bool = knob(True, "a flag")
    res: tuple[int, ...] = knob((1, 2), "a tuple")
    opt: float | None = knob(None, "optional")


def test_a_knob_at_its_neutral_value_keeps_the_hash_of_the_config_before_it():
    assert config_hash(OuterLater()) == config_hash(Outer())  # the ids of earlier runs hold
    assert config_hash(OuterLater(), "sphere", 0) == config_hash(Outer(), "sphere", 0)
    later = apply_overrides(OuterLater(), ["sdf.taper=0.5"])
    assert config_hash(later) != config_hash(Outer())
    assert identity_dict(OuterLater())["sdf"] == to_dict(Inner())
    assert identity_dict(later)["sdf"]["taper"] == 0.5
    assert to_dict(OuterLater())["sdf"]["taper"] == 0.0  # written configs stay complete
