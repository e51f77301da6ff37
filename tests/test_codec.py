"""Typed results as cache records (femgran._codec): exact round trips, only the listed classes rebuilt, and the
memo that lets a warm study read its lattice-stage answers."""

import collections
import enum
import math
import pathlib
from dataclasses import dataclass, field

import numpy as np
import pytest

from femgran import _codec
from femgran._cache import ResultCache
from femgran._codec import RecordError, content_digest, decode, encode, memoized


@dataclass(frozen=True)
class Leaf:
    name: str
    value: float
    flag: bool = False


@dataclass(frozen=True, eq=False)
class Tree:
    leaves: tuple
    table: dict
    grid: np.ndarray
    extra: list = field(default_factory=list)
    none: object = None


TYPES = (Leaf, Tree)


def _tree():
    grid = np.array([[1.0, np.nan, -np.inf], [np.inf, 2.5, 0.0]])
    return Tree(leaves=(Leaf("a", 1.0), Leaf("b", math.nan, True)),
                table={("alternating", 3): np.arange(4, dtype=np.int64), "k": {"nested": (1, 2.0, "x")}},
                grid=grid, extra=[np.float64(0.1), np.int32(7), np.bool_(True), -math.inf, None])


def _same(a, b):
    """Equal values and equal types all the way down (NaN equal to NaN)."""
    assert type(a) is type(b), (type(a), type(b))
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)  # NaN positions must agree
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    elif isinstance(a, dict):
        assert list(a) == list(b)
        for k in a:
            _same(a[k], b[k])
    elif isinstance(a, (float, np.inexact)):
        assert (np.isnan(a) and np.isnan(b)) or (a == b and np.signbit(np.real(a)) == np.signbit(np.real(b)))
    elif hasattr(a, "__dataclass_fields__"):
        for k in a.__dataclass_fields__:
            _same(getattr(a, k), getattr(b, k))
    else:
        assert a == b


def test_round_trip_keeps_values_types_and_non_finite_numbers():
    t = _tree()
    arrays, meta = encode(t, TYPES)
    # every array the cache holds is finite: NaN and inf travel as masks
    assert all(np.all(np.isfinite(a)) for a in arrays.values() if a.dtype.kind in "fc")
    back = decode(arrays, meta, TYPES, expect=Tree)
    _same(back, t)  # numpy scalars come back as numpy scalars of their dtype
    assert content_digest(back) == content_digest(t)


@pytest.mark.parametrize("value", [np.array(5.0), np.array(np.nan), np.array([1 + 2j, complex(np.inf, 1), complex(1, np.nan)]),
                                   np.array([np.nan, 1.0], dtype=np.float32), np.array([[True, False]]),
                                   np.zeros((0, 3)), np.float32(np.nan), np.complex128(complex(-np.inf, 0)),
                                   np.uint8(7), np.arange(6.0).reshape(2, 3)[:, ::2], -0.0])
def test_arrays_and_scalars_keep_shape_dtype_and_non_finite_values(value):
    arrays, meta = encode(value)
    back = decode(arrays, meta, ())
    _same(back, value)
    if isinstance(value, np.ndarray) and value.dtype.kind == "c":
        np.testing.assert_array_equal(np.isinf(back.real), np.isinf(value.real))
    assert content_digest(back) == content_digest(value)


def test_digest_tells_shapes_and_dtypes_apart():
    assert content_digest(np.array(5.0)) != content_digest(np.array([5.0]))
    assert content_digest(np.float32(0.5)) != content_digest(0.5)
    # a solve's float64 and int scalars digest as the JSON record's Python numbers do
    assert content_digest((np.float64(0.5), np.int64(3))) == content_digest((0.5, 3))


def test_round_trip_through_the_result_cache(tmp_path):
    cache = ResultCache(tmp_path)
    arrays, meta = encode(_tree(), TYPES)
    cache.store("codec-test", "k", arrays, meta)
    back = cache.read("codec-test", "k", lambda a, m: decode(a, m, TYPES))
    assert back is not None and content_digest(back) == content_digest(_tree())


def test_decode_builds_only_the_listed_classes():
    arrays, meta = encode(_tree(), TYPES)
    with pytest.raises(RecordError, match="does not build"):
        decode(arrays, meta, (Tree,))  # Leaf not allowed
    forged = {"v": {"~c": "subprocess.Popen", "f": {"args": "true"}}}
    with pytest.raises(RecordError, match="subprocess.Popen"):
        decode({}, forged, TYPES)


@pytest.mark.parametrize("meta", [{"v": {"~a": "missing"}}, {"v": {"~f": "1e999"}}, {"v": {}}, {"w": 1},
                                  {"v": {"~c": f"{Leaf.__module__}.Leaf", "f": {"name": "a", "value": 1.0, "bogus": 2}}},
                                  {"v": {"~c": f"{Leaf.__module__}.Leaf", "f": {"name": "a"}}}])
def test_a_bad_record_is_a_record_error(meta):
    with pytest.raises(RecordError):
        decode({}, meta, TYPES)


@dataclass(frozen=True)
class WithHidden:
    x: float
    y: float = field(default=0.0, init=False)


class Colour(enum.IntEnum):
    RED = 1


Pair = collections.namedtuple("Pair", "a b")


@pytest.mark.parametrize("obj", [{1, 2}, np.array(["a"]), np.array([object()]), object(), b"bytes", 1j,
                                 np.ma.masked_array([1.0, 2.0], [True, False]), Colour.RED, Pair(1, 2),
                                 pathlib.Path("x"), WithHidden(1.0), "deep"])
def test_what_cannot_be_recorded_is_refused(obj):
    if isinstance(obj, str):  # a list nested deeper than any result
        obj = _deep(100)
    with pytest.raises(RecordError):
        encode(obj)


def _forged(tree, arrays=None):
    return decode(arrays or {}, {"v": tree}, explanation_types())


def explanation_types():
    from femgran.study.competing import explanation_result_types

    return explanation_result_types()


def test_a_crafted_record_is_refused_not_followed():
    """Classes that refuse their fields, nesting, repeated arrays, the wrong result type: each a RecordError
    (which the cache's reader rejects and recomputes), never another exception."""
    from femgran.fem.magnet import MagnetSpec

    spec = {"~c": f"{MagnetSpec.__module__}.MagnetSpec", "f": {"diameter": 0.01, "height": 0.02, "material": "x"}}
    with pytest.raises(RecordError, match="MagnetSpec"):
        _forged(spec)
    with pytest.raises(RecordError, match="deeper"):
        _forged(_deep_record(900))
    big = {"a0": np.zeros(1000)}
    with pytest.raises(RecordError, match="twice"):
        _forged([{"~a": "a0"}] * 50, big)
    with pytest.raises(RecordError):
        _forged({"~x": "not a dtype", "re": {"~a": "a0"}, "im": {"~a": "a0"}}, big)
    with pytest.raises(RecordError, match="not a"):
        decode({}, {"v": {"~t": [5]}}, TYPES, expect=Tree)
    with pytest.raises(RecordError, match="mask"):
        decode({"a0": np.zeros(3), "a1": np.zeros(2, dtype=bool)}, {"v": {"~a": "a0", "masks": {"nan": "a1"}}}, ())


def _deep(n):
    v = []
    for _ in range(n):
        v = [v]
    return v


def _deep_record(n):
    v = {"~t": []}
    for _ in range(n):
        v = {"~t": [v]}
    return v


def test_encode_refuses_a_class_decode_would_not_build():
    with pytest.raises(RecordError, match="Leaf"):
        encode(_tree(), (Tree,))


def test_digest_tells_apart_what_differs():
    a = content_digest(_tree())
    assert a == content_digest(_tree())
    assert a != content_digest(Tree(_tree().leaves, _tree().table, _tree().grid + 1e-15))
    assert content_digest((1, 2)) != content_digest([1, 2])  # a tuple is not a list
    assert content_digest(np.zeros(3)) != content_digest(np.zeros(3, dtype=np.float32))
    # a dict's order is not content (a cold run's solutions arrive as they finish, a warm run's in plan order)
    d = {("a", 1): np.arange(3.0), "b": np.ones(2), 3: [np.zeros(1)]}
    assert content_digest(d) == content_digest(dict(reversed(list(d.items()))))
    assert content_digest(d) != content_digest({**d, "b": np.ones(2) * 2})
    # NaN's position is content
    assert content_digest(np.array([np.nan, 1.0])) != content_digest(np.array([1.0, np.nan]))


def test_memoized_computes_once_and_recomputes_on_changed_inputs(tmp_path):
    cache, calls = ResultCache(tmp_path), []

    def compute():
        calls.append(1)
        return _tree()

    first, cached = memoized(cache, "codec-test", (1.0, "x"), TYPES, compute)
    assert not cached and len(calls) == 1
    again, cached = memoized(cache, "codec-test", (1.0, "x"), TYPES, compute)
    assert cached and len(calls) == 1 and content_digest(again) == content_digest(first)
    # a tampered entry (another class named) is rejected and computed again
    (entry,) = (tmp_path / "results" / "codec-test").glob("*.npz")
    with np.load(entry) as z:
        arrays = {k: z[k] for k in z.files if not k.startswith("__")}
    cache.store("codec-test", entry.stem, arrays, {"v": {"~c": "os.system", "f": {}}})
    _, cached = memoized(cache, "codec-test", (1.0, "x"), TYPES, compute)
    assert not cached and len(calls) == 2 and cache.rejected
    _, cached = memoized(cache, "codec-test", (1.0 + 1e-12, "x"), TYPES, compute)
    assert not cached and len(calls) == 3


def test_memoized_does_not_cache_without_the_source_digest(tmp_path, monkeypatch):
    monkeypatch.setattr(_codec, "_SOURCE_DIGEST", [None])
    cache, calls = ResultCache(tmp_path), []
    for _ in range(2):
        _, cached = memoized(cache, "codec-test", 1, TYPES, lambda: calls.append(1) or Leaf("a", 1.0))
        assert not cached
    assert len(calls) == 2 and not (tmp_path / "results" / "codec-test").exists()


def test_an_unrecordable_result_is_returned_and_said(tmp_path, capsys):
    cache = ResultCache(tmp_path)
    got, cached = memoized(cache, "codec-test", 1, (Leaf,), lambda: _tree())
    assert isinstance(got, Tree) and not cached
    assert "not cached" in capsys.readouterr().err


def test_no_source_files_no_memo(tmp_path, monkeypatch):
    """A .pyc-only install: no source to hash, so every version would key alike: nothing is memoized."""
    fake = tmp_path / "pkg" / "_codec.pyc"
    fake.parent.mkdir()
    monkeypatch.setattr(_codec, "__file__", str(fake))
    monkeypatch.setattr(_codec, "_SOURCE_DIGEST", [])
    assert _codec.source_digest() is None
    assert _codec.memo_key(ResultCache(tmp_path), "codec-test", 1) is None


def test_source_digest_changes_with_the_source(tmp_path, monkeypatch):
    digest = _codec.source_digest()
    assert digest is not None and len(digest) == 64
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "a.py").write_text("x = 1\n")
    fake = pkg / "_codec.py"
    fake.write_text("")
    monkeypatch.setattr(_codec, "__file__", str(fake))
    monkeypatch.setattr(_codec, "_SOURCE_DIGEST", [])
    one = _codec.source_digest()
    (pkg / "a.py").write_text("x = 2\n")
    monkeypatch.setattr(_codec, "_SOURCE_DIGEST", [])
    assert _codec.source_digest() != one


def test_memo_key_follows_numpy_and_scipy(tmp_path, monkeypatch):
    cache = ResultCache(tmp_path)
    a = _codec.memo_key(cache, "codec-test", (1, 2))
    assert a == _codec.memo_key(cache, "codec-test", (1, 2)) and a != _codec.memo_key(cache, "codec-test", (1, 3))
    monkeypatch.setattr(_codec, "_numerics_versions", lambda: {"numpy": "0.0", "scipy": "0.0"})
    assert _codec.memo_key(cache, "codec-test", (1, 2)) != a
    assert _codec.memo_key(None, "codec-test", (1, 2)) is None
    assert _codec.memo_key(ResultCache(enabled=False), "codec-test", (1, 2)) is None
