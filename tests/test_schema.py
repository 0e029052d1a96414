"""The shared schema machinery (schema/): overrides, errors as YAML paths, identity and hash."""

from __future__ import annotations

import dataclasses
from typing import Annotated, Literal

import pytest
from pydantic import Field, ValidationError, field_validator

from schema import (
    AS_TUPLE,
    ConfigError,
    Explain,
    Inline,
    Neutral,
    StrictModel,
    all_keys,
    apply_overrides,
    config_hash,
    did_you_mean,
    field_help,
    flatten,
    from_dict,
    identity_dict,
    located,
    neutral_values,
    parse_override_args,
    parse_value,
    problems,
    tagged_union,
    to_dict,
    unflatten,
)


class Inner(StrictModel):
    gradient: Literal["analytic", "numerical"] = Field(
        "numerical", description="how normals are computed"
    )
    eps_cells: float = Field(1.0, description="finite-difference step in cells", gt=0)
    levels: int = Field(16, description="hash levels", ge=1)


class Outer(StrictModel):
    sdf: Inner = Field(Inner(), description="the SDF")
    name: str = Field("x", description="a name")
    flag: bool = Field(True, description="a flag")
    res: Annotated[tuple[int, ...], AS_TUPLE] = Field((1, 2), description="a tuple")
    opt: float | None = Field(None, description="optional")


def test_apply_overrides_parses_strings_and_types():
    cfg = apply_overrides(Outer(), ["sdf.gradient=analytic", "sdf.eps_cells=0.5", "flag=false"])
    assert cfg.sdf.gradient == "analytic" and cfg.sdf.eps_cells == 0.5 and cfg.flag is False
    cfg = apply_overrides(Outer(), {"sdf.levels": 8, "res": [3, 4, 5], "opt": "2", "name": "007"})
    assert cfg.sdf.levels == 8 and cfg.res == (3, 4, 5) and cfg.opt == 2.0 and cfg.name == "007"
    assert isinstance(cfg.opt, float)  # an int for a float field is stored as a float
    assert Outer().sdf.levels == 16  # frozen: the default is untouched
    with pytest.raises(ValidationError):
        cfg.sdf.levels = 3  # frozen


def test_exponent_without_a_dot_is_a_number():
    # YAML 1.1 reads "1e-4" as a string; a float field must still take it (and a matrix's value)
    cfg = apply_overrides(Outer(), ["sdf.eps_cells=1e-4", "opt=5E-3"])
    assert cfg.sdf.eps_cells == 1e-4 and cfg.opt == 5e-3
    assert apply_overrides(Outer(), {"sdf.eps_cells": "2e1"}).sdf.eps_cells == 20.0
    assert parse_value("1e-4") == 1e-4 and parse_value("1e-4", keep_str=True) == "1e-4"
    assert parse_value("[1, 2]") == [1, 2] and parse_value("null") is None


def test_a_nested_mapping_sets_the_keys_of_a_section():
    cfg = apply_overrides(Outer(), {"sdf": {"levels": 4}})
    assert cfg.sdf.levels == 4 and cfg.sdf.eps_cells == 1.0  # the other keys keep their values


def test_unknown_key_gets_did_you_mean():
    with pytest.raises(
        ConfigError, match=r"unknown config key 'sdf\.gradiant'.*sdf\.gradient"
    ) as e:
        apply_overrides(Outer(), ["sdf.gradiant=analytic"])
    assert str(e.value).count("'sdf.gradient'") == 1  # each suggestion once
    with pytest.raises(
        ConfigError, match=r"unknown config key 'sdff\.levels'. Did you mean 'sdf\.levels'"
    ):
        apply_overrides(Outer(), ["sdff.levels=3"])


@pytest.mark.parametrize(
    "item, pattern",
    [
        ("sdf.gradient=symbolic", "not one of"),
        ("sdf.levels=1.5", "expected an integer"),
        ("flag=maybe", "expected true or false"),
        ("flag=1", "expected true or false"),
        ("sdf.levels=true", "expected an integer"),
        ("sdf.eps_cells=abc", "expected a number"),
        ("sdf=3", "is a section"),
        ("sdf.levels.x=3", r"sdf\.levels is not a config section"),
        ("novalue", "key=value"),
        ("sdf.eps_cells=0", r"sdf\.eps_cells must be > 0, got 0"),
        ("sdf.levels=0", r"sdf\.levels must be >= 1, got 0"),
        ("sdf.eps_cells=.nan", r"sdf\.eps_cells must be a finite number, got nan"),
        ("opt=.inf", r"opt must be a finite number, got inf"),
        ("opt=-.inf", r"opt must be a finite number, got -inf"),
        ("res=[1, x]", r"res\[1\]: expected an integer, got 'x'"),
    ],
)
def test_wrong_values_raise(item, pattern):
    with pytest.raises(ConfigError, match=pattern):
        apply_overrides(Outer(), [item])


def test_every_problem_is_in_the_one_line_message():
    with pytest.raises(ConfigError) as e:
        apply_overrides(Outer(), ["sdf.levels=0", "flag=maybe", "sdf.gradiant=x"])
    text = str(e.value)
    assert "\n" not in text and text.count(";") == 2
    assert "sdf.levels" in text and "flag" in text and "sdf.gradiant" in text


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
    assert to_dict(Outer())["res"] == [1, 2]  # tuples become lists (YAML / JSON)


def test_config_hash_is_sha256_of_the_sorted_json():
    import hashlib
    import json

    body = {"b": [1, 2], "a": {"c": 0.5}}
    expect = hashlib.sha256(json.dumps([body, "x", 3], sort_keys=True).encode()).hexdigest()
    assert config_hash(body, "x", 3) == expect[:16]  # a plain mapping is hashed as it is
    assert config_hash({"a": {"c": 0.5}, "b": (1, 2)}, "x", 3) == expect[:16]


class InnerLater(StrictModel):
    """Inner after a knob was added whose neutral value reproduces the old behaviour."""

    gradient: Literal["analytic", "numerical"] = Field(
        "numerical", description="how normals are computed"
    )
    eps_cells: float = Field(1.0, description="finite-difference step in cells", gt=0)
    levels: int = Field(16, description="hash levels", ge=1)
    taper: Annotated[float, Neutral(0.0)] = Field(0.0, description="a knob added later")


class OuterLater(StrictModel):
    sdf: InnerLater = Field(InnerLater(), description="the SDF")
    name: str = Field("x", description="a name")
    flag: bool = Field(True, description="a flag")
    res: Annotated[tuple[int, ...], AS_TUPLE] = Field((1, 2), description="a tuple")
    opt: float | None = Field(None, description="optional")


def test_a_knob_at_its_neutral_value_keeps_the_hash_of_the_config_before_it():
    assert config_hash(OuterLater()) == config_hash(Outer())  # the ids of earlier runs hold
    assert config_hash(OuterLater(), "sphere", 0) == config_hash(Outer(), "sphere", 0)
    later = apply_overrides(OuterLater(), ["sdf.taper=0.5"])
    assert config_hash(later) != config_hash(Outer())
    assert identity_dict(OuterLater())["sdf"] == to_dict(Inner())
    assert identity_dict(later)["sdf"]["taper"] == 0.5
    assert to_dict(OuterLater())["sdf"]["taper"] == 0.0  # written configs stay complete
    assert neutral_values(InnerLater) == {"taper": 0.0}


@dataclasses.dataclass(frozen=True)
class Settings:
    """A plain dataclass (the MVS settings): the same neutral mechanism."""

    patch: int = 5
    sigma: Annotated[float, Neutral(0.0)] = 0.0


def test_neutral_values_of_a_dataclass():
    assert neutral_values(Settings) == {"sigma": 0.0}
    assert identity_dict(Settings()) == {"patch": 5}
    assert identity_dict(Settings(sigma=0.1)) == {"patch": 5, "sigma": 0.1}


def test_key_value_parsing_flatten_and_unflatten():
    assert parse_override_args(["a.b=1", " c = x=y "]) == {"a.b": "1", "c": "x=y"}
    with pytest.raises(ValueError, match="needs the form key=value, e.g. w=1"):
        parse_override_args(["nope"], ValueError, "w=1")
    assert flatten({"a": {"b": 1, "c": {"d": 2}}, "e.f": 3, "g": {}}) == {
        "a.b": 1,
        "a.c.d": 2,
        "e.f": 3,
    }
    assert unflatten({"a.b": 1, "a.c": 2, "d": 3}) == {"a": {"b": 1, "c": 2}, "d": 3}
    with pytest.raises(ConfigError, match="a is not a config section"):
        unflatten({"a": 1, "a.b": 2})


def test_did_you_mean():
    assert did_you_mean("grad.mdoe", ["grad.mode", "sampling"]) == " Did you mean 'grad.mode'?"
    assert did_you_mean("zzz", ["grad.mode"]) == ""
    assert did_you_mean("ab", ["abc", "abc", "abd"]).count("'abc'") == 1


# --- pydantic errors as YAML paths ---


class Leaf(StrictModel):
    type: Literal["leaf"] = Field("leaf", repr=False)
    size: float = Field(description="a size", gt=0, le=1)


class Pair(StrictModel):
    type: Literal["pair"] = Field("pair", repr=False)
    parts: Annotated[tuple[AnyNode, ...], AS_TUPLE] = Field(description="the parts")


AnyNode = tagged_union((Leaf, Pair), "type")
Pair.model_rebuild()


class Item(StrictModel):
    node: Annotated[AnyNode, Inline()] = Field(description="a node")
    tag: str = Field(description="a tag")


class Doc(StrictModel):
    items: Annotated[tuple[Item, ...], AS_TUPLE] = Field(description="the items")
    named: dict[str, AnyNode] = Field({}, description="named nodes")
    seeds: Annotated[tuple[int, ...], AS_TUPLE, Explain("expected a list of integers")] = ()
    count: int = Field(1, ge=1)

    @field_validator("named")
    @classmethod
    def _no_x(cls, named: dict) -> dict:
        if "x" in named:
            raise located(("x",), "x is reserved")
        return named


def _paths(data: dict) -> list[str]:
    with pytest.raises(ValidationError) as e:
        Doc.model_validate(data)
    return [str(p) for p in problems(e.value, Doc, data)]


def test_problems_name_the_yaml_path_without_tags_or_inlined_fields():
    data = {
        "items": [
            {"type": "leaf", "size": 2, "tag": "a"},
            {"type": "pair", "parts": [{"type": "leaf", "size": -1}, {"type": "leef"}], "tag": 1},
            {"type": "leaf", "size": 0.5, "tag": "b", "colour": 3},
            {"size": 0.5, "tag": "c"},
        ],
        "named": {"p": {"type": "leaf", "size": float("nan")}, "x": {"type": "leaf", "size": 1}},
        "count": 0,
    }
    assert _paths(data) == [
        "items[0].size: 2 must be in (0, 1]",
        "items[1].parts[0].size: -1 must be in (0, 1]",
        "items[1].parts[1].type: 'leef' is not one of ['leaf', 'pair']. Did you mean 'leaf'?",
        "items[1].tag: expected a string, got 1",
        "items[2].colour: unknown key. Allowed: size.",
        "items[3].type: missing required key (one of ['leaf', 'pair'])",
        "named.p.size: nan must be a finite number",
        "count: 0 must be >= 1",
    ]
    data["named"] = {"x": {"type": "leaf", "size": 1}}
    del data["count"]
    assert "named.x: x is reserved" in _paths(data)  # a validator's own, more precise place


def test_an_explained_field_is_one_problem_and_missing_keys_name_their_help():
    assert _paths({"items": [{"type": "leaf", "tag": "a"}], "seeds": [1, "a", 2.5]}) == [
        "items[0].size: missing required key (a size)",
        "seeds: expected a list of integers, got [1, 'a', 2.5]",
    ]
    assert _paths({"items": "x"}) == ["items: expected a list, got 'x'"]
    assert _paths([1]) == ["<top level>: expected a mapping, got list [1]"]


def test_docs_name_types_ranges_and_defaults():
    from schema.docs import markdown, rows, type_text

    assert type_text(Annotated[float, Field(gt=0, le=1)]) == "float in (0, 1]"
    assert type_text(Annotated[int, Field(ge=1)] | None) == "int >= 1 or null"
    assert type_text(Literal["a", "b", "c"]) == "`a`, `b` or `c`"
    assert type_text(Annotated[tuple[int, ...], Field(min_length=1)]) == "list of int (non-empty)"
    assert type_text(tuple[float, float, float]) == "3 × float"
    table, below = rows(Doc)
    assert [r.key for r in table] == ["items", "named", "seeds", "count"]
    assert [(r.type, r.default) for r in table][-1] == ("int >= 1", "1")
    assert [path for path, _, _ in below] == ["items[i]", "named.<name>"]
    assert markdown(table[-1:]).splitlines()[-1] == "| `count` | int >= 1 | `1` |  |"
    item, _ = rows(Item)  # an inlined tagged union: its tag beside the siblings
    assert [(r.key, r.type) for r in item] == [("type", "`leaf` or `pair`"), ("tag", "str")]
