"""TOML machinery for scenes: locating keys by line and reading typed values with precise errors.

This private module owns :class:`SceneError` (re-exported by :mod:`femgran.study.scene`,
its public home), loading TOML text, the line-number scanner :func:`_key_lines`, the
typed table reader :class:`_Reader` (numbers, strings, lists, materials, each checked
for type, range and unit, with errors naming file, line and key) and :func:`_known`
(the keys a dataclass accepts). It knows nothing of what a scene contains; the
tables and their cross-checks live in :mod:`femgran.study.scene`.

Like the scene module it imports only the standard library and femgran's materials.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import fields

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from ..materials import NDFEB, STEEL_440C, Material


class SceneError(ValueError):
    """A malformed scene; the message names the file, line and key."""

    __module__ = "femgran.study.scene"  # its public home, where it is imported from


# ----------------------------------------------------------------------------- loading


def _load(text: str, source: str) -> dict:
    """The TOML text parsed, or :class:`SceneError` naming ``source``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{source}: not valid TOML: {exc}") from None


# ----------------------------------------------------------------------------- locating keys


_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\"' ]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\-]+|\"[^\"]*\")\s*=")


def _key_lines(text: str) -> dict:
    """{(table, index, key): line} and {(table, index): header line} of a TOML text.

    ``index`` counts ``[[table]]`` entries (0 for plain tables); enough for scenes,
    which use no dotted keys or multi-line inline tables.
    """
    lines: dict = {}
    table, index = "", 0
    counts: dict = {}
    for n, raw in enumerate(text.splitlines(), start=1):
        m = _HEADER.match(raw)
        if m:
            table = m.group(2).strip().strip("\"'")
            if m.group(1) == "[[":
                index = counts.get(table, -1) + 1
                counts[table] = index
            else:
                index = 0
            lines.setdefault((table, index), n)
            continue
        m = _KEY.match(raw)
        if m:
            lines.setdefault((table, index, m.group(1).strip('"')), n)
    return lines


# ----------------------------------------------------------------------------- reading


class _Reader:
    """Typed access to one table with errors naming file, line and key."""

    def __init__(self, source: str, lines: dict, table: str, index: int | None, data: dict):
        self.source, self.lines, self.table, self.index = source, lines, table, index
        self.data = data
        self.used: set = set()

    def label(self, key: str | None = None) -> str:
        t = self.table if self.index is None else f"{self.table}[{self.index}]"
        return t if key is None else f"{t}.{key}"

    def where(self, key: str | None = None) -> str:
        i = self.index or 0
        n = self.lines.get((self.table, i, key)) if key is not None else None
        n = n or self.lines.get((self.table, i))
        return f"{self.source}:{n}" if n else self.source

    def fail(self, key: str | None, message: str):
        what = f"key '{self.label(key)}'" if key is not None else f"table [{self.label()}]"
        raise SceneError(f"{self.where(key)}: {what}: {message}")

    def _get(self, key, default, required):
        self.used.add(key)
        if key not in self.data:
            stem = key.split("_")[0]
            if stem != key and stem in self.data and stem not in self.used:
                self.fail(stem, f"has no unit: write {key!r}")
            if required:
                self.fail(None, f"missing required key '{key}'")
            return default, False
        return self.data[key], True

    def number(self, key, default=None, *, required=False, lo=None, hi=None, lo_open=True, hi_open=True,
               integer=False):
        v, given = self._get(key, default, required)
        if not given:
            return v
        kind = "an integer" if integer else "a number"
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
            self.fail(key, f"must be {kind}, got {type(v).__name__} {v!r}")
        if not math.isfinite(v):
            self.fail(key, f"must be finite, got {v!r}")
        self._range(key, v, lo, hi, lo_open, hi_open)
        return int(v) if integer else float(v)

    def _range(self, key, v, lo, hi, lo_open, hi_open):
        if lo is not None and (v <= lo if lo_open else v < lo):
            self.fail(key, f"must be {'>' if lo_open else '>='} {lo:g}, got {v!r}")
        if hi is not None and (v >= hi if hi_open else v > hi):
            self.fail(key, f"must be {'<' if hi_open else '<='} {hi:g}, got {v!r}")

    def string(self, key, default=None, *, required=False, choices=None):
        v, given = self._get(key, default, required)
        if not given:
            return v
        if not isinstance(v, str):
            self.fail(key, f"must be a string, got {type(v).__name__} {v!r}")
        if choices is not None and v not in choices:
            self.fail(key, f"must be one of {', '.join(choices)}; got {v!r}")
        return v

    def numbers(self, key, default=None, *, required=False, lo=None, lo_open=True, integer=False, length=None):
        v, given = self._get(key, default, required)
        if not given:
            return v
        kind = "integers" if integer else "numbers"
        if not isinstance(v, list):
            self.fail(key, f"must be a list of {kind}, got {type(v).__name__} {v!r}")
        if not v:
            self.fail(key, "must not be empty")
        if length is not None and len(v) != length:
            self.fail(key, f"must have {length} values, got {len(v)}")
        out = []
        for x in v:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or (integer and not isinstance(x, int)):
                self.fail(key, f"must be a list of {kind}, got {type(x).__name__} {x!r} in it")
            if not math.isfinite(x):
                self.fail(key, f"values must be finite, got {x!r}")
            self._range(key, x, lo, None, lo_open, True)
            out.append(int(x) if integer else float(x))
        return tuple(out)

    def strings(self, key, default=None, *, required=False, choices=None):
        v, given = self._get(key, default, required)
        if not given:
            return v
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            self.fail(key, f"must be a list of strings, got {v!r}")
        if not v:
            self.fail(key, "must not be empty")
        for x in v:
            if choices is not None and x not in choices:
                self.fail(key, f"unknown value {x!r}; choose from {', '.join(choices)}")
        if len(set(v)) != len(v):
            self.fail(key, f"has repeated values: {v!r}")
        return tuple(v)

    def material(self, default: Material) -> Material:
        name = self.string("material", None)
        mat = default
        if name is not None:
            presets = {m.name.lower(): m for m in (STEEL_440C, NDFEB)}
            if name.lower() not in presets:
                self.fail("material", f"unknown material {name!r}; choose from {', '.join(presets)} "
                                      "(or give E_GPa, nu, rho_kg_m3)")
            mat = presets[name.lower()]
        E = self.number("E_GPa", None, lo=0)
        nu = self.number("nu", None, lo=-1, hi=0.5)
        rho = self.number("rho_kg_m3", None, lo=0)
        changes = {k: v for k, v in (("E", None if E is None else E * 1e9), ("nu", nu), ("rho", rho))
                   if v is not None}
        return mat.replace(**changes) if changes else mat

    def finish(self, known: tuple) -> None:
        """Reject keys that were not read: unknown ones, and those missing their unit."""
        for key in self.data:
            if key in self.used:
                continue
            unit = [k for k in known if k.startswith(key + "_")]
            if unit:
                self.fail(key, f"has no unit: write {' or '.join(repr(u) for u in unit)}")
            close = [k for k in known if k.lower() == key.lower()]
            hint = f" (did you mean {close[0]!r}?)" if close else f"; known keys: {', '.join(known)}"
            self.fail(key, f"unknown key{hint}")


def _known(cls, extra=()) -> tuple:
    """The keys a table read into dataclass ``cls`` accepts: its fields, then ``extra``, without repeats."""
    names = [f.name for f in fields(cls)] + list(extra)
    return tuple(dict.fromkeys(names))


def _table_reader(source: str, lines: dict, data: dict, key: str, required: bool = False, why: str = "") -> _Reader:
    """A reader of the plain table ``[key]`` of ``data`` (empty when absent and not ``required``)."""
    v = data.get(key)
    if v is None:
        if required:
            raise SceneError(f"{source}: missing table [{key}]{why}")
        v = {}
    if not isinstance(v, dict):
        raise SceneError(f"{source}: [{key}] must be a table (write [{key}]), got {type(v).__name__}")
    return _Reader(source, lines, key, None, v)
