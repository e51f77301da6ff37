"""Typed results as cache records: frozen dataclasses to (arrays, JSON) and back, without pickle.

:func:`encode` walks a result — dataclasses, tuples, lists, dicts, numbers, strings, None and numpy
arrays — into the two parts of a :class:`~femgran._cache.ResultCache` entry: a dict of numeric arrays
and a JSON-able tree that names them. :func:`decode` rebuilds it, instantiating only the dataclasses
it is given (``types``): a record names its classes, and a name outside that list is an error, so an
entry read from a shared cache folder can build nothing but femgran's own result types (a pickle can
run any code). Non-finite floats are kept (the cache refuses NaN in an array, and so does strict
JSON): an array's NaN and infinities travel as masks beside its finite values.

:func:`content_digest` is the SHA-256 of an object's encoding, and :func:`memoized` keeps a result
computed from some inputs in the cache under the digest of those inputs and of femgran's source code
(:func:`source_digest`): a warm run reads the study's lattice-stage answers instead of recomputing them,
and any edit to the code, the scene or an input computes them again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

__all__ = ["encode", "decode", "content_digest", "source_digest", "memo_key", "recall", "remember", "memoized",
           "RecordError"]

_ARRAY, _TUPLE, _DICT, _CLASS, _FLOAT = "~a", "~t", "~d", "~c", "~f"
_SPECIAL = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


class RecordError(TypeError):
    """An object :func:`encode` cannot record, or a record :func:`decode` cannot rebuild."""


def _type_name(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


class _Encoder:
    """``canonical``: the form :func:`content_digest` hashes — a dict's entries in the order of their keys, an
    array named by its content — so equal content digests alike whatever order a dict was filled in (a cold
    run's solutions arrive as the workers finish them, a warm run's in the plan's order)."""

    def __init__(self, types: Iterable[type] | None = None, canonical: bool = False):
        self.arrays: dict = {}
        self.types = None if types is None else {_type_name(t) for t in types}
        self.canonical = canonical

    def array(self, a: np.ndarray) -> dict:
        if a.dtype.kind not in "biufc":
            raise RecordError(f"an array of dtype {a.dtype} cannot be recorded (numbers only)")
        if self.canonical:
            c = np.ascontiguousarray(a)
            name = "h" + hashlib.sha256(f"{c.dtype.str}|{c.shape}|".encode() + c.tobytes()).hexdigest()[:40]
        else:
            name = f"a{len(self.arrays)}"
        node = {_ARRAY: name}
        if a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
            masks = {"nan": np.isnan(a), "inf": np.isposinf(a.real) if a.dtype.kind == "f" else None,
                     "-inf": np.isneginf(a.real) if a.dtype.kind == "f" else None}
            if a.dtype.kind == "c":  # complex: NaN or inf in either part, recorded as a NaN
                masks = {"nan": ~np.isfinite(a), "inf": None, "-inf": None}
            finite = np.where(np.isfinite(a), a, 0)
            for tag, m in masks.items():
                if m is not None and m.any():
                    self.arrays[f"{name}{tag}"] = m
                    node.setdefault("masks", []).append(tag)
            a = finite
        self.arrays[name] = np.ascontiguousarray(a)
        return node

    def __call__(self, obj):
        if obj is None or isinstance(obj, (bool, str)):
            return obj
        if isinstance(obj, (int, np.integer)) and not isinstance(obj, np.bool_):
            return int(obj)
        if isinstance(obj, np.bool_):
            return bool(obj)
        if isinstance(obj, (float, np.floating)):
            v = float(obj)
            if math.isfinite(v):
                return v
            return {_FLOAT: "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")}
        if isinstance(obj, np.ndarray):
            return self.array(obj)
        if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
            name = _type_name(type(obj))
            if self.types is not None and name not in self.types:
                raise RecordError(f"a {name} is not among the types its record may be rebuilt with")
            return {_CLASS: name,
                    "f": {f.name: self(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}}
        if isinstance(obj, tuple):
            return {_TUPLE: [self(v) for v in obj]}
        if isinstance(obj, list):
            return [self(v) for v in obj]
        if isinstance(obj, dict):
            items = [[self(k), self(v)] for k, v in obj.items()]
            if self.canonical:
                items.sort(key=lambda kv: json.dumps(kv[0], sort_keys=True))
            return {_DICT: items}
        raise RecordError(f"a {type(obj).__module__}.{type(obj).__qualname__} cannot be recorded")


def encode(obj, types: Iterable[type] | None = None) -> tuple[dict, dict]:
    """(arrays, meta) of ``obj``: numeric arrays by name, and the JSON-able tree naming them (``meta["v"]``).

    ``types``: the dataclasses :func:`decode` will be allowed to build; another one in ``obj`` is a
    :class:`RecordError` here, when it is stored, not when it is read back.
    """
    enc = _Encoder(types)
    tree = enc(obj)
    return enc.arrays, {"v": tree}


def decode(arrays: dict, meta: dict, types: Iterable[type]):
    """The object :func:`encode` recorded as ``(arrays, meta)``; its dataclasses must be among ``types``.

    Raises :class:`RecordError` on a record that names another class, misses an array, or does not
    have the recorded shape of a tree.
    """
    known = {_type_name(t): t for t in types}

    def build(node):
        if node is None or isinstance(node, (bool, int, float, str)):
            return node
        if isinstance(node, list):
            return [build(v) for v in node]
        if not isinstance(node, dict) or len(node) == 0:
            raise RecordError(f"not a record node: {node!r:.80}")
        if _ARRAY in node:
            name = node[_ARRAY]
            if not isinstance(name, str) or name not in arrays:
                raise RecordError(f"the record names an array {name!r:.40} it does not hold")
            a = np.array(arrays[name])
            for tag in node.get("masks", ()):
                if tag not in _SPECIAL or f"{name}{tag}" not in arrays:
                    raise RecordError(f"array {name}: no mask {tag!r:.20}")
                m = np.asarray(arrays[f"{name}{tag}"], dtype=bool)
                if m.shape != a.shape:
                    raise RecordError(f"array {name}: its {tag} mask has another shape")
                a[m] = _SPECIAL[tag]
            return a
        if _FLOAT in node:
            if node[_FLOAT] not in _SPECIAL:
                raise RecordError(f"not a float: {node[_FLOAT]!r:.20}")
            return _SPECIAL[node[_FLOAT]]
        if _TUPLE in node:
            return tuple(build(v) for v in node[_TUPLE])
        if _DICT in node:
            return {_hashable(build(k)): build(v) for k, v in node[_DICT]}
        if _CLASS in node:
            cls = known.get(node[_CLASS])
            if cls is None:
                raise RecordError(f"the record names a class femgran does not build from records: {node[_CLASS]!r:.80}")
            fields = node.get("f")
            if not isinstance(fields, dict):
                raise RecordError(f"{node[_CLASS]}: no fields")
            try:
                return cls(**{k: build(v) for k, v in fields.items()})
            except TypeError as exc:  # a field the class does not have, or lacks
                raise RecordError(f"{node[_CLASS]}: {exc}") from None
        raise RecordError(f"not a record node: {node!r:.80}")

    if not isinstance(meta, dict) or "v" not in meta:
        raise RecordError("not a record")
    return build(meta["v"])


def _hashable(key):
    if isinstance(key, (list, np.ndarray)):
        raise RecordError("a dict key must be a number, string or tuple")
    return key


def content_digest(obj) -> str:
    """SHA-256 of ``obj``'s encoding (its classes, values and array bytes): equal for equal content, whatever the
    order a dict was filled in."""
    enc = _Encoder(canonical=True)
    meta = {"v": enc(obj)}
    arrays = enc.arrays
    h = hashlib.sha256(json.dumps(meta, sort_keys=True).encode())
    for name in sorted(arrays):
        a = arrays[name]
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


_SOURCE_DIGEST: list = []


def source_digest() -> str | None:
    """SHA-256 of every ``.py`` file of the installed femgran package (paths and bytes), or None when its
    source cannot be read (then nothing is memoized: a changed program must not read an old answer)."""
    if not _SOURCE_DIGEST:
        root = Path(__file__).resolve().parent
        h = hashlib.sha256()
        try:
            for p in sorted(root.rglob("*.py")):
                h.update(str(p.relative_to(root)).encode() + b"\0")
                h.update(p.read_bytes())
        except OSError:
            _SOURCE_DIGEST.append(None)
        else:
            _SOURCE_DIGEST.append(h.hexdigest())
    return _SOURCE_DIGEST[0]


def memo_key(cache, kind: str, inputs) -> str | None:
    """The cache key of a ``kind`` result computed from ``inputs`` by this femgran's source, or None when nothing
    is memoized (no cache, or the source cannot be read)."""
    from ._cache import result_key

    code = source_digest()
    if cache is None or not cache.enabled or code is None:
        return None
    return result_key(kind, {"inputs": content_digest(inputs), "code": code})


def recall(cache, kind: str, key: str | None, types: Iterable[type]):
    """The result stored under ``key`` (rebuilt with ``types`` only), or None."""
    if key is None:
        return None
    types = tuple(types)
    return cache.read(kind, key, lambda arrays, meta: decode(arrays, meta, types))


def remember(cache, kind: str, key: str | None, types: Iterable[type], result) -> None:
    """Store ``result`` under ``key``; one that cannot be recorded with ``types`` is said once on stderr, not stored."""
    if key is None:
        return
    try:
        arrays, meta = encode(result, types)
    except RecordError as exc:
        print(f"femgran: the {kind} result is not cached ({exc})", file=sys.stderr, flush=True)
    else:
        cache.store(kind, key, arrays, meta)


def memoized(cache, kind: str, inputs, types: Iterable[type], compute: Callable[[], object]):
    """``compute()``, or its earlier value from ``cache`` (a :class:`~femgran._cache.ResultCache`) when
    ``inputs`` (anything :func:`encode` records) and femgran's source are unchanged; (result, was_cached).

    The entry is the result's :func:`encode` record; it is rebuilt with ``types`` only. A result that
    cannot be recorded is returned uncached, said once on stderr.
    """
    key = memo_key(cache, kind, inputs)
    got = recall(cache, kind, key, types)
    if got is not None:
        return got, True
    result = compute()
    remember(cache, kind, key, types, result)
    return result, False
