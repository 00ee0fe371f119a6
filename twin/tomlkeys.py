"""Typed, key-checked access to one table of a TOML file.

Every error names the file and the dotted key (``run.step_deg``,
``connection[2].to``) and the allowed range, as the project rules ask.
Unknown keys are errors too: a typo must not silently fall back to a default.
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from .errors import ScenarioError

__all__ = ["Table", "MISSING"]


class _Missing:
    def __repr__(self) -> str:
        return "MISSING"


MISSING: Any = _Missing()


class Table:
    """One TOML table, its dotted path in the file, and the keys read from it.

    Parameters
    ----------
    data : dict
        The parsed table.
    file : Path
        The file it came from (named in every error).
    path : str
        Dotted key of this table in the file ("" for the root).
    """

    def __init__(self, data: dict, file: Path, path: str = ""):
        self.data = data
        self.file = Path(file)
        self.path = path
        self._used: set[str] = set()

    def key(self, name: str) -> str:
        """Dotted path of ``name`` inside this table."""
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str, message: str) -> ScenarioError:
        """A :class:`ScenarioError` naming the file and the key ``name``."""
        return ScenarioError(f"{self.file}: key '{self.key(name)}': {message}")

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: Any = MISSING) -> Any:
        self._used.add(name)
        if name in self.data:
            return self.data[name]
        if default is MISSING:
            raise self.error(name, "missing (required)")
        return default

    def str(self, name: str, default: Any = MISSING, choices: tuple[str, ...] | None = None) -> Any:
        value = self.raw(name, default)
        if value is default and default is not MISSING:
            return value
        if not isinstance(value, str):
            raise self.error(name, f"must be a string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.error(name, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
        return value

    def float(self, name: str, default: Any = MISSING, minimum: float | None = None,
              maximum: float | None = None, exclusive_minimum: bool = False) -> Any:
        value = self.raw(name, default)
        if value is default and default is not MISSING:
            return value
        # (abs(v) <= max compares exactly: no overflow for TOML's arbitrary-size integers; NaN fails it)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not abs(value) <= sys.float_info.max:
            raise self.error(name, f"must be a finite number, got {value!r}")
        value = float(value)
        low_bad = minimum is not None and (value <= minimum if exclusive_minimum else value < minimum)
        if low_bad or (maximum is not None and value > maximum):
            lo = "" if minimum is None else (f"> {minimum:g}" if exclusive_minimum else f">= {minimum:g}")
            hi = "" if maximum is None else f"<= {maximum:g}"
            allowed = " and ".join(s for s in (lo, hi) if s)
            raise self.error(name, f"must be {allowed}, got {value:g}")
        return value

    def int(self, name: str, default: Any = MISSING, minimum: int | None = None,
            maximum: int | None = None) -> Any:
        value = self.raw(name, default)
        if value is default and default is not MISSING:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"must be an integer, got {value!r}")
        if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
            rng = f"{'' if minimum is None else minimum}..{'' if maximum is None else maximum}"
            raise self.error(name, f"must be in {rng}, got {value}")
        return value

    def bool(self, name: str, default: Any = MISSING) -> Any:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"must be true or false, got {value!r}")
        return value

    def str_list(self, name: str, default: Any = MISSING) -> Any:
        value = self.raw(name, default)
        if value is default and default is not MISSING:
            return value
        if isinstance(value, str):
            return (value,)
        if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
            raise self.error(name, f"must be a string or a non-empty list of strings, got {value!r}")
        return tuple(value)

    def table(self, name: str, default: Any = MISSING) -> Any:
        value = self.raw(name, default)
        if value is default and default is not MISSING:
            return value
        if not isinstance(value, dict):
            raise self.error(name, f"must be a table, got {value!r}")
        return Table(value, self.file, self.key(name))

    def tables(self, name: str, required: bool = False) -> list["Table"]:
        """An array of tables (``[[name]]``); each element named ``name[i]`` (1-based)."""
        value = self.raw(name, MISSING if required else [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.error(name, "must be an array of tables ([[...]])")
        if required and not value:
            raise self.error(name, "must have at least one entry")
        return [Table(v, self.file, f"{self.key(name)}[{i}]") for i, v in enumerate(value, start=1)]

    def finish(self) -> None:
        """Raise on keys that were present but never read (typos, unsupported options)."""
        unknown = sorted(set(self.data) - self._used)
        if unknown:
            raise self.error(unknown[0], f"unknown key (allowed here: {', '.join(sorted(self._used)) or 'none'})")
