"""Typed results as cache records (femgran._codec): exact round trips, only the listed classes rebuilt, and the
memo that lets a warm study read its lattice-stage answers."""

import math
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
    elif isinstance(a, float):
        assert (math.isnan(a) and math.isnan(b)) or a == b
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
    back = decode(arrays, meta, TYPES)
    # numpy scalars come back as the Python numbers they equal
    expected = Tree(t.leaves, t.table, t.grid, [0.1, 7, True, -math.inf, None])
    _same(back, expected)
    assert content_digest(back) == content_digest(t)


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


@pytest.mark.parametrize("obj", [{1, 2}, np.array(["a"]), np.array([object()]), object(), b"bytes"])
def test_what_cannot_be_recorded_is_refused(obj):
    with pytest.raises(RecordError):
        encode(obj)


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
