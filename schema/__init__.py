"""The schema machinery every config and file format of surfbench is built on (pydantic v2).

A strict frozen base model, the one did-you-mean, the one key=value parser, flatten/unflatten,
the neutral-value mechanism behind run ids and cache keys, pydantic errors as this project's
YAML paths, and the reference-docs generator. It imports nothing of synthetic, recon, eval or
ablations: they all sit on it.
"""

from __future__ import annotations

from schema.identity import config_hash, from_dict, identity_dict, neutral_values, to_dict
from schema.model import (
    AS_TUPLE,
    Count,
    Explain,
    Inline,
    Neutral,
    NonNegative,
    NonNegativeInt,
    Positive,
    StrictModel,
    Unit,
    tag_field,
    tagged_union,
)
from schema.overrides import (
    ConfigError,
    all_keys,
    apply_overrides,
    config_message,
    field_help,
    field_type,
    flatten,
    parse_override_args,
    parse_value,
    unflatten,
)
from schema.problems import Problem, located, problems
from schema.suggest import did_you_mean

__all__ = [
    "AS_TUPLE",
    "ConfigError",
    "Count",
    "Explain",
    "Inline",
    "Neutral",
    "NonNegative",
    "NonNegativeInt",
    "Positive",
    "Problem",
    "StrictModel",
    "Unit",
    "all_keys",
    "apply_overrides",
    "config_hash",
    "config_message",
    "did_you_mean",
    "field_help",
    "field_type",
    "flatten",
    "from_dict",
    "identity_dict",
    "located",
    "neutral_values",
    "parse_override_args",
    "parse_value",
    "problems",
    "tag_field",
    "tagged_union",
    "to_dict",
    "unflatten",
]
