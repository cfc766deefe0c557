"""Configs: the TOML schema of the ``panflow`` command, checked by the crate's own loader."""

from __future__ import annotations

import json
import math
import os
from typing import Any, Dict, List, Union

import numpy as np

from . import _panflow
from ._panflow import ConfigError

PathLike = Union[str, "os.PathLike[str]"]


def _literal(value: Any) -> str:
    """A Python value as the TOML the config's ``key=value`` overrides read."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        # TOML's words for the non-finite, so that the loader refuses them by name.
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_literal(v) for v in value) + "]"
    raise ConfigError(f"a config value must be a number, a bool, a string or a list, not {type(value).__name__}")


class Config:
    """A run's configuration, checked field by field as the command checks it.

    ``Config()`` is the embedded default (the paper's toroidal point);
    :meth:`from_file` reads a TOML file. Set any dotted field with ``cfg[key] = value``
    or :meth:`set`; an unknown field, a wrong type or a value out of range raises
    :class:`ConfigError` (a ``ValueError``) naming the field, and leaves the config as
    it was.
    """

    __slots__ = ("_toml",)

    def __init__(self) -> None:
        self._toml: str = _panflow.default_toml()

    @classmethod
    def from_file(cls, path: PathLike) -> "Config":
        """The config in a TOML file (FileNotFoundError if there is none)."""
        c = cls.__new__(cls)
        c._toml = _panflow.config_load(os.fspath(path))
        return c

    @classmethod
    def from_toml(cls, text: str) -> "Config":
        """A config from TOML text (fields left out take their defaults)."""
        c = cls.__new__(cls)
        c._toml = _panflow.config_check(text, [])
        return c

    def set(self, key: str, value: Any) -> "Config":
        """Set the dotted field ``key`` (e.g. ``"particles.n"``); returns the config."""
        self._toml = _panflow.config_check(self._toml, [f"{key}={_literal(value)}"])
        return self

    def update(self, fields: Dict[str, Any]) -> "Config":
        """Set several fields at once, checked together (fields that depend on each
        other, such as ``init.kind`` and ``init.file``); returns the config."""
        sets = [f"{k}={_literal(v)}" for k, v in fields.items()]
        self._toml = _panflow.config_check(self._toml, sets)
        return self

    def __setitem__(self, key: str, value: Any) -> None:
        self.set(key, value)

    def __getitem__(self, key: str) -> Any:
        """A field's value (KeyError for a name that is not a field)."""
        return json.loads(_panflow.config_get(self._toml, key))

    def to_toml(self) -> str:
        """Every field as TOML: what ``panflow run CONFIG`` reads back to the same run."""
        return self._toml

    def copy(self) -> "Config":
        """An independent copy."""
        c = Config.__new__(Config)
        c._toml = self._toml
        return c

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Config) and other._toml == self._toml

    def __repr__(self) -> str:
        return f"<panflow.Config scene={self['scene']!r} n={self['particles.n']}>"


def config_reference() -> List[Dict[str, Any]]:
    """Every config field: ``name``, ``unit``, ``default``, ``allowed`` and ``meaning``."""
    return [
        {"name": n, "unit": u, "default": json.loads(d) if d else None, "allowed": a, "meaning": m}
        for n, u, d, a, m in _panflow.config_reference()
    ]
