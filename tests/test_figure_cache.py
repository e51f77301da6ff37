"""The report's figures through the result cache: a figure drawn before from the same inputs is copied byte for
byte, not drawn; other inputs draw anew; a bad entry is drawn again."""

import math

import numpy as np
import pytest

from femgran._cache import ResultCache
from femgran.report import figures
from femgran.report.figures import FIGURE_KIND, FigureRenderer


def _job(edge=1870.0):
    bars = {"Hertz, rigid magnet": [2900.0, 2800.0], "rough, rigid magnet": [1900.0, math.nan]}
    return ("gap_edges.png", "gap_edge_figure", (["tall", "short"], bars, edge, 1e-3), 1)


def _draw(out, cache, job):
    r = FigureRenderer(workers=1, cache=cache)
    r.add(out, job)
    r.finish()
    return r, (out / job[0]).read_bytes()


def test_a_figure_drawn_before_is_copied_not_drawn(tmp_path, monkeypatch):
    cache = ResultCache(tmp_path / "cache")
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir(), (tmp_path / "c").mkdir()
    first, png = _draw(tmp_path / "a", cache, _job())
    assert first.n_drawn == 1 and first.n_cached == 0 and png.startswith(b"\x89PNG")
    # drawing is deterministic: the same inputs drawn again without a cache give the same bytes
    _, again = _draw(tmp_path / "c", None, _job())
    assert again == png

    def no_drawing(*a, **k):
        raise AssertionError("drawn although cached")

    with monkeypatch.context() as m:
        m.setattr(figures, "_render", no_drawing)
        second, copied = _draw(tmp_path / "b", cache, _job())
    assert second.n_cached == 1 and second.n_drawn == 0 and copied == png
    # another input: drawn
    third, other = _draw(tmp_path / "b", cache, _job(edge=1900.0))
    assert third.n_drawn == 1 and other != png


def test_a_bad_figure_entry_is_drawn_again(tmp_path):
    cache = ResultCache(tmp_path / "cache")
    out = tmp_path / "out"
    out.mkdir()
    _, png = _draw(out, cache, _job())
    (entry,) = (tmp_path / "cache" / "results" / FIGURE_KIND).glob("*.npz")
    cache.store(FIGURE_KIND, entry.stem, {"png": np.frombuffer(b"GIF89a not a png", dtype=np.uint8)}, {})
    r, redrawn = _draw(out, cache, _job())
    assert r.n_drawn == 1 and redrawn == png and cache.rejected


@pytest.mark.parametrize("cache", [None, ResultCache(enabled=False)])
def test_without_a_cache_every_figure_is_drawn(tmp_path, cache):
    for _ in range(2):
        r, _ = _draw(tmp_path, cache, _job())
        assert r.n_drawn == 1 and r.n_cached == 0


def test_a_user_style_draws_anew(tmp_path, monkeypatch):
    """A matplotlibrc of the user's changes the figures: it is part of their key."""
    cache = ResultCache(tmp_path / "cache")
    out = tmp_path / "out"
    out.mkdir()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLCONFIGDIR", str(tmp_path / "mplconfig"))
    _draw(out, cache, _job())
    r, _ = _draw(out, cache, _job())
    assert r.n_cached == 1
    (tmp_path / "matplotlibrc").write_text("lines.linewidth: 3\n")
    r, _ = _draw(out, cache, _job())
    assert r.n_drawn == 1 and r.n_cached == 0
