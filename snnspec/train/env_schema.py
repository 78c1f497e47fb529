"""The environment section of an experiment spec as pydantic models, derived from ``EnvConfig``'s dataclasses.

One source of truth: every field, type and default comes from :mod:`snnspec.sim.config`; this module only
turns them into strict pydantic models (unknown keys and wrong types are located errors like everywhere else
in the language) and adds the choices the dataclasses keep as plain strings. The semantic checks
(``EnvConfig.validate``: ranges low <= high, ...) run after, on the built config.
"""

from __future__ import annotations

import dataclasses
import types
from functools import lru_cache
from typing import Annotated, Any, Literal, Optional, Union, get_args, get_origin, get_type_hints

from pydantic import ConfigDict, Field, create_model

from snnspec.sim import config as env_config

#: string fields with a closed set of values (the dataclasses type them as ``str``)
CHOICES: dict[tuple[str, str], Any] = {
    ("RandomizationConfig", "mode"): Literal["uniform", "grid"],
    ("TerrainConfig", "preset"): Literal["flat", "paper", "table1", "custom"],
    ("EnvConfig", "privileged"): Literal[env_config.PRIVILEGED_MODES],
}
_CONFIG = ConfigDict(extra="forbid", strict=True)


def _field_type(owner: type, name: str, tp: Any) -> Any:
    if (owner.__name__, name) in CHOICES:
        return CHOICES[(owner.__name__, name)]
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return model_of(tp)
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        return Optional[_field_type(owner, name, args[0])]
    if origin is tuple:  # YAML writes (low, high) as a list
        (item,) = set(get_args(tp))
        n = len(get_args(tp))
        return Annotated[list[item], Field(min_length=n, max_length=n)]  # type: ignore[valid-type]
    return tp


@lru_cache(maxsize=None)
def model_of(cls: type) -> Any:
    """A strict pydantic model with the fields of dataclass ``cls``; every field optional (defaults are the
    dataclass's, filled in by ``EnvConfig.from_dict``)."""
    hints = get_type_hints(cls)
    fields: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        tp = _field_type(cls, f.name, hints[f.name])
        fields[f.name] = (Optional[tp], Field(default=None, description=_describe(cls, f)))
    return create_model(cls.__name__.removesuffix("Config") + "Section", __config__=_CONFIG,
                        __doc__=(cls.__doc__ or "").strip(), **fields)


def _describe(cls: type, f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        return f"default: {f.default!r}"
    return ""


def env_section_model() -> Any:
    """The model of an experiment's ``env:`` section (``EnvConfig``)."""
    return model_of(env_config.EnvConfig)


def prune_none(data: Any) -> Any:
    """Drop the ``None`` fields a validated section fills in, leaving what the spec said."""
    if isinstance(data, dict):
        return {k: prune_none(v) for k, v in data.items() if v is not None}
    return data
