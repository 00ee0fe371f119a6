"""Checks of the engine and lubricator states restored from a saved (possibly foreign) FMU state.

The states are small JSON-able dicts (``get_state``); a restored one may come
from a file someone else wrote, so each value is checked for kind (a number,
not a string or a boolean), finiteness and range before the simulator takes
it, and the simulator assigns nothing until every value has passed.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

from ringpack.errors import InputError

__all__ = ["check_state", "state_number", "state_count"]


def check_state(state: Any, model: str, version: int) -> None:
    """Raise :class:`InputError` unless ``state`` is a dict of ``model`` at ``version``."""
    if not isinstance(state, Mapping):
        raise InputError(f"{model} state must be a mapping, got {type(state).__name__}")
    if state.get("model") != model:
        raise InputError(f"state is not a {model} state: model = {str(state.get('model'))[:80]!r}")
    if state.get("version") != version:
        raise InputError(f"{model} state version {str(state.get('version'))[:20]!r}, expected {version}")


def state_number(state: Mapping, key: str, unit: str, minimum: float | None = None) -> float:
    """``state[key]`` as a finite float, ``>= minimum`` if given. [unit]

    Raises
    ------
    InputError
        Missing, not a number (strings and booleans are not), not finite or below ``minimum``.
    """
    if key not in state:
        raise InputError(f"state lacks {key!r}")
    value = state[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"state {key} must be a finite number, got {str(value)[:40]!r} {unit}")
    if minimum is not None and value < minimum:
        raise InputError(f"state {key} = {value!r} {unit} must be >= {minimum!r}")
    return float(value)


def state_count(state: Mapping, key: str) -> int:
    """``state[key]`` as an integer ``>= 0`` (an int, not a float or boolean)."""
    value = state.get(key)
    if type(value) is not int or value < 0:
        raise InputError(f"state {key} must be an integer >= 0, got {str(value)[:40]!r}")
    return value
