"""Typed configs from ``params.yaml`` sections: one place that turns a mapping into a frozen
dataclass, so every config casts and rejects keys the same way.

Values are cast to the type of the field's default (YAML writes ``20`` where a float is meant,
and lists where a tuple is); a boolean field takes only a boolean, because ``bool("false")`` is
True. A *strict* section is the config and nothing else, so an unknown key there is a typo and
an error naming the section; a lenient one (for example ``train.cvae``, which also holds the
stage's epochs and batch size) ignores keys that are not fields.
"""

from __future__ import annotations

import dataclasses
from typing import TypeVar

from pregrasp.errors import ManifestError

T = TypeVar("T")


def _cast(value, default, section: str, name: str):
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ManifestError(f"expected true or false, got {value!r}", field=f"{section}.{name}")
        return value
    try:
        if isinstance(default, int):
            return int(value)
        if isinstance(default, float):
            return float(value)
        if isinstance(default, str):
            return str(value)
        if isinstance(default, tuple):
            return tuple(value)
    except (TypeError, ValueError):
        raise ManifestError(f"expected a {type(default).__name__}, got {value!r}",
                            field=f"{section}.{name}") from None
    return value


def config_from_dict(cls: type[T], d: dict | None, section: str, *, strict: bool = True) -> T:
    """An instance of the dataclass ``cls`` from the ``params.yaml`` mapping ``d`` (None: all
    defaults). ``section`` (for example ``"plan.mppi"``) names the mapping in errors."""
    d = dict(d or {})
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - set(fields))
    if strict and unknown:
        raise ManifestError(f"unknown keys {unknown}; expected some of {sorted(fields)}", field=section)
    kw = {}
    for name, value in d.items():
        if name not in fields:
            continue
        f = fields[name]
        default = f.default if f.default is not dataclasses.MISSING else None
        kw[name] = _cast(value, default, section, name)
    return cls(**kw)


__all__ = ["config_from_dict"]
