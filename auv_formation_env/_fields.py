"""The two checks every ``from_dict`` of the package shares: unknown keys, and lists read as tuples."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


def check_keys(data: dict[str, Any], known: Iterable[str], where: str) -> None:
    """Raise ValueError naming ``where``, the unknown keys and the known ones."""
    known = set(known)
    unknown = set(data) - known
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {sorted(unknown)}; known keys are {sorted(known)}")


def tuples(value: Any) -> Any:
    """Lists (from TOML/YAML/JSON) as tuples, nested ones too: the frozen dataclasses hold tuples."""
    return tuple(tuples(v) for v in value) if isinstance(value, list) else value
