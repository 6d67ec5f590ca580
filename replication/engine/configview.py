"""What a stage may read of the configuration: the dotted fields it declares, and nothing else (:class:`ConfigView`).

A stage's cache key hashes the values of the fields it declares, so a stage that could read an undeclared field
would have a key that misses one of its inputs; computing on a view makes that mistake an immediate error.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from replication.config import Config


class UndeclaredRead(AttributeError):
    """A stage read a configuration field that it does not declare (its cache key would not cover it)."""


def field_value(config: Config, path: str) -> Any:
    """The value at a dotted configuration path such as ``"view.beta"`` or ``"scene"``."""
    value: Any = config
    for name in path.split("."):
        if not dataclasses.is_dataclass(value) or name not in {f.name for f in dataclasses.fields(value)}:
            raise ValueError(f"configuration field {path!r} does not exist")
        value = getattr(value, name)
    return value


class ConfigView:
    """The part of a configuration that a stage declares it reads; reading anything else raises.

    A stage's cache key hashes the values of the fields it declares, so a
    stage that could read an undeclared field would have a key that misses one
    of its inputs.  Stages are computed with a view, which makes that mistake
    an immediate :class:`UndeclaredRead` instead of a stale result.
    """

    def __init__(self, target: Any, reads: tuple[str, ...], stage: str, prefix: str = ""):
        self._target, self._reads, self._stage, self._prefix = target, tuple(reads), stage, prefix

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        path = self._prefix + name
        if path in self._reads or any(path.startswith(r + ".") for r in self._reads):
            return getattr(self._target, name)
        if any(r.startswith(path + ".") for r in self._reads):
            return ConfigView(getattr(self._target, name), self._reads, self._stage, path + ".")
        raise UndeclaredRead(f"stage {self._stage!r} read the configuration field {path!r}, which it does not "
                             f"declare (it reads {', '.join(self._reads) or 'nothing'})")

    def __repr__(self) -> str:
        return f"ConfigView({self._stage!r}, reads={self._reads})"
