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

_ARRAY, _TUPLE, _DICT, _CLASS, _FLOAT, _SCALAR, _COMPLEX = "~a", "~t", "~d", "~c", "~f", "~s", "~x"
_SPECIAL = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


class RecordError(TypeError):
    """An object :func:`encode` cannot record, or a record :func:`decode` cannot rebuild."""


def _type_name(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


_MAX_DEPTH = 64  # deeper than any femgran result; a deeper record is refused, not recursed into


class _Encoder:
    """``canonical``: the form :func:`content_digest` hashes — a dict's entries in the order of their keys, an
    array named by its content, numpy's float64/int/bool scalars as the Python numbers they equal — so equal
    content digests alike whatever order a dict was filled in (a cold run's solutions arrive as the workers
    finish them, a warm run's in the plan's order) and whether a number came from a solve or a JSON record."""

    def __init__(self, types: Iterable[type] | None = None, canonical: bool = False):
        self.arrays: dict = {}
        self.types = None if types is None else {_type_name(t) for t in types}
        self.canonical = canonical

    def _store(self, a: np.ndarray) -> str:
        c = np.require(a, requirements="C")  # keeps a 0-d array 0-d (ascontiguousarray would not)
        if self.canonical:
            name = "h" + hashlib.sha256(f"{c.dtype.str}|{c.shape}|".encode() + c.tobytes()).hexdigest()[:40]
        else:
            name = f"a{len(self.arrays)}"
        self.arrays[name] = c
        return name

    def array(self, a: np.ndarray) -> dict:
        if type(a) is not np.ndarray:  # a masked array, a matrix: their extra meaning would be lost
            raise RecordError(f"a {type(a).__qualname__} cannot be recorded (plain arrays only)")
        if a.dtype.kind not in "biufc":
            raise RecordError(f"an array of dtype {a.dtype} cannot be recorded (numbers only)")
        if a.dtype.kind == "c":  # its parts apart, so inf and NaN in either keep their place
            return {_COMPLEX: a.dtype.str, "re": self.array(np.array(a.real)), "im": self.array(np.array(a.imag))}
        node = {}
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            masks = {"nan": np.isnan(a), "inf": np.isposinf(a), "-inf": np.isneginf(a)}
            node["masks"] = {tag: self._store(m) for tag, m in masks.items() if m.any()}
            a = np.where(np.isfinite(a), a, a.dtype.type(0))
        node[_ARRAY] = self._store(a)
        return node

    def scalar(self, obj: np.generic):
        kind = obj.dtype.kind
        if kind not in "biufc":
            raise RecordError(f"a numpy {obj.dtype} scalar cannot be recorded")
        if self.canonical and (kind in "biu" or obj.dtype == np.float64):
            return self(obj.item())
        return {_SCALAR: obj.dtype.str, "a": self.array(np.array(obj))}

    def __call__(self, obj, depth: int = 0):
        if depth > _MAX_DEPTH:
            raise RecordError(f"nested deeper than {_MAX_DEPTH}")
        t = type(obj)
        if obj is None or t in (bool, str, int):
            return obj
        if t is float:
            if math.isfinite(obj):
                return obj
            return {_FLOAT: "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")}
        if isinstance(obj, np.generic):
            return self.scalar(obj)
        if isinstance(obj, np.ndarray):
            return self.array(obj)
        d = depth + 1
        if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
            name = _type_name(t)
            if self.types is not None and name not in self.types:
                raise RecordError(f"a {name} is not among the types its record may be rebuilt with")
            lost = [f.name for f in dataclasses.fields(obj) if not f.init and f.compare]
            if lost:  # a field __init__ does not take, yet part of the value: it could not be rebuilt
                raise RecordError(f"{name}: fields {lost} are not __init__ arguments")
            return {_CLASS: name,
                    "f": {f.name: self(getattr(obj, f.name), d) for f in dataclasses.fields(obj) if f.init}}
        if t is tuple:
            return {_TUPLE: [self(v, d) for v in obj]}
        if t is list:
            return [self(v, d) for v in obj]
        if t is dict:
            items = [[self(k, d), self(v, d)] for k, v in obj.items()]
            if self.canonical:
                items.sort(key=lambda kv: json.dumps(kv[0], sort_keys=True))
            return {_DICT: items}
        # subclasses too (an IntEnum, a namedtuple, a Path): what they add would not come back
        raise RecordError(f"a {t.__module__}.{t.__qualname__} cannot be recorded")


def encode(obj, types: Iterable[type] | None = None) -> tuple[dict, dict]:
    """(arrays, meta) of ``obj``: numeric arrays by name, and the JSON-able tree naming them (``meta["v"]``).

    ``types``: the dataclasses :func:`decode` will be allowed to build; another one in ``obj`` is a
    :class:`RecordError` here, when it is stored, not when it is read back.
    """
    enc = _Encoder(types)
    tree = enc(obj)
    return enc.arrays, {"v": tree}


def decode(arrays: dict, meta: dict, types: Iterable[type], expect: type | None = None):
    """The object :func:`encode` recorded as ``(arrays, meta)``; its dataclasses must be among ``types``, and
    the whole an instance of ``expect`` when given.

    Raises :class:`RecordError` on a record that names another class, misses an array or names one twice,
    is nested too deep, does not have the shape of a record, or whose classes refuse their fields (any
    exception their ``__init__`` raises): a crafted entry is refused, never followed.
    """
    known = {}
    for t in types:
        if known.setdefault(_type_name(t), t) is not t:
            raise RecordError(f"two classes are named {_type_name(t)}")
    used = set()

    def take(name):
        if not isinstance(name, str) or name not in arrays:
            raise RecordError(f"the record names an array {name!r:.40} it does not hold")
        if name in used:  # each array is recorded once: a second reference would copy it again
            raise RecordError(f"the record names array {name} twice")
        used.add(name)
        return np.array(arrays[name])

    def array(node):
        if _COMPLEX in node:
            dt = np.dtype(node[_COMPLEX])
            if dt.kind != "c":
                raise RecordError(f"not a complex dtype: {node[_COMPLEX]!r:.20}")
            re, im = build_array(node.get("re")), build_array(node.get("im"))
            if re.shape != im.shape:
                raise RecordError("the parts of a complex array differ in shape")
            out = np.empty(re.shape, dtype=dt)
            out.real, out.imag = re, im
            return out
        a = take(node[_ARRAY])
        masks = node.get("masks", {})
        if not isinstance(masks, dict) or (masks and a.dtype.kind != "f"):
            raise RecordError("bad masks")
        for tag, name in masks.items():
            if tag not in _SPECIAL:
                raise RecordError(f"no mask {tag!r:.20}")
            m = take(name)
            if m.dtype != bool or m.shape != a.shape:
                raise RecordError(f"the {tag} mask is not a boolean of the array's shape")
            a[m] = _SPECIAL[tag]
        return a

    def build_array(node):
        if not isinstance(node, dict) or not (_ARRAY in node or _COMPLEX in node):
            raise RecordError("not an array node")
        return array(node)

    def build(node, depth=0):
        if depth > _MAX_DEPTH:
            raise RecordError(f"nested deeper than {_MAX_DEPTH}")
        d = depth + 1
        if node is None or isinstance(node, (bool, int, float, str)):
            return node
        if isinstance(node, list):
            return [build(v, d) for v in node]
        if not isinstance(node, dict) or len(node) == 0:
            raise RecordError(f"not a record node: {node!r:.80}")
        if _ARRAY in node or _COMPLEX in node:
            return array(node)
        if _SCALAR in node:
            a = build_array(node.get("a"))
            if a.shape != () or a.dtype.str != node[_SCALAR]:
                raise RecordError("a scalar node that is not a 0-d array of its dtype")
            return a[()]
        if _FLOAT in node:
            if node[_FLOAT] not in _SPECIAL:
                raise RecordError(f"not a float: {node[_FLOAT]!r:.20}")
            return _SPECIAL[node[_FLOAT]]
        if _TUPLE in node:
            return tuple(build(v, d) for v in _listed(node[_TUPLE]))
        if _DICT in node:
            out = {}
            for kv in _listed(node[_DICT]):
                if not (isinstance(kv, list) and len(kv) == 2):
                    raise RecordError("a dict entry is not a (key, value) pair")
                out[_hashable(build(kv[0], d))] = build(kv[1], d)
            return out
        if _CLASS in node:
            cls = known.get(node[_CLASS])
            if cls is None:
                raise RecordError(f"the record names a class femgran does not build from records: {node[_CLASS]!r:.80}")
            fields = node.get("f")
            if not isinstance(fields, dict):
                raise RecordError(f"{node[_CLASS]}: no fields")
            values = {k: build(v, d) for k, v in fields.items()}
            try:
                return cls(**values)
            except Exception as exc:  # a field it lacks or refuses (its __post_init__ checks): a bad record
                raise RecordError(f"{node[_CLASS]}: {type(exc).__name__}: {exc}"[:200]) from None
        raise RecordError(f"not a record node: {node!r:.80}")

    if not isinstance(meta, dict) or "v" not in meta:
        raise RecordError("not a record")
    try:
        out = build(meta["v"])
    except RecordError:
        raise
    except Exception as exc:  # anything else a crafted record provokes (a dtype string numpy refuses, ...)
        raise RecordError(f"a malformed record ({type(exc).__name__}: {exc})"[:200]) from None
    if expect is not None and not isinstance(out, expect):
        raise RecordError(f"the record holds a {type(out).__qualname__}, not a {expect.__qualname__}")
    return out


def _listed(v) -> list:
    if not isinstance(v, list):
        raise RecordError("a tuple or dict node without its list")
    return v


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
            files = sorted(root.rglob("*.py"))
            for p in files:
                h.update(str(p.relative_to(root)).encode() + b"\0")
                h.update(p.read_bytes())
        except OSError:
            files = []
        # no source found (a .pyc-only or zipped install): every version would hash alike, so nothing is memoized
        _SOURCE_DIGEST.append(h.hexdigest() if files else None)
    return _SOURCE_DIGEST[0]


def _numerics_versions() -> dict:
    """numpy's and SciPy's versions: a result computed with others may differ in its round-off."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in ("numpy", "scipy"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:  # pragma: no cover - both are dependencies
            out[name] = "unknown"
    return out


def memo_key(cache, kind: str, inputs) -> str | None:
    """The cache key of a ``kind`` result computed from ``inputs`` by this femgran's source (and numpy's and
    SciPy's versions), or None when nothing is memoized (no cache, or the source cannot be read)."""
    from ._cache import result_key

    from ._version import __version__

    code = source_digest()
    if cache is None or not cache.enabled or code is None:
        return None
    try:
        inputs_digest = content_digest(inputs)
    except RecordError as exc:  # an input that cannot be digested: computed, not memoized
        print(f"femgran: the {kind} result is not cached ({exc})", file=sys.stderr, flush=True)
        return None
    return result_key(kind, {"inputs": inputs_digest, "code": code, "femgran": __version__, **_numerics_versions()})


def recall(cache, kind: str, key: str | None, types: Iterable[type], expect: type | None = None):
    """The result stored under ``key`` (rebuilt with ``types`` only; an instance of ``expect``), or None.

    A memo entry is checked for its structure and its classes (:func:`decode`), not for physical ranges as the
    solves' entries are: it cannot run code, and is as sound as the cache folder it is read from."""
    if key is None:
        return None
    types = tuple(types)
    return cache.read(kind, key, lambda arrays, meta: decode(arrays, meta, types, expect))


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


def memoized(cache, kind: str, inputs, types: Iterable[type], compute: Callable[[], object],
             expect: type | None = None):
    """``compute()``, or its earlier value from ``cache`` (a :class:`~femgran._cache.ResultCache`) when
    ``inputs`` (anything :func:`encode` records) and femgran's source are unchanged; (result, was_cached).

    The entry is the result's :func:`encode` record; it is rebuilt with ``types`` only. A result that
    cannot be recorded is returned uncached, said once on stderr.
    """
    types = tuple(types)
    key = memo_key(cache, kind, inputs)
    got = recall(cache, kind, key, types, expect)
    if got is not None:
        return got, True
    result = compute()
    remember(cache, kind, key, types, result)
    return result, False
