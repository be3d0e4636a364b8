"""The checks every ``from_dict`` and options dataclass of the package shares: unknown keys, numbers, lists as tuples."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np


def check_keys(data: dict[str, Any], known: Iterable[str], where: str) -> None:
    """Raise ValueError naming ``where``, the unknown keys and the known ones."""
    known = set(known)
    unknown = set(data) - known
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {sorted(unknown)}; known keys are {sorted(known)}")


def tuples(value: Any) -> Any:
    """Lists (from TOML/YAML/JSON) as tuples, nested ones too: the frozen dataclasses hold tuples."""
    return tuple(tuples(v) for v in value) if isinstance(value, list) else value


def check_number(value: Any, where: str, minimum: float = 0.0, strict: bool = False) -> None:
    """Raise naming ``where`` unless ``value`` is a real, finite number >= ``minimum`` (> with ``strict``).

    ``bool`` is refused: ``True`` is an int to Python, never a weight or a gain to a user.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{where}: expected a number, got {type(value).__name__} {value!r}")
    if not np.isfinite(value):
        raise ValueError(f"{where} must be finite, got {value!r}")
    if value < minimum or (strict and value == minimum):
        raise ValueError(f"{where} must be {'>' if strict else '>='} {minimum:g}, got {value!r}")
