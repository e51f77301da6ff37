"""Features a measurement shows, read the same way from a measured and from a predicted spectrum.

One documented extractor (DESIGN §6.2), applied to the velocity amplitude of a
finite chain's last bead against frequency, in dB:

- **resonances**: local maxima of the level with a prominence of at least
  ``prominence_dB`` (:func:`scipy.signal.find_peaks`), located to a fraction of the
  frequency step by a parabola through the three samples around each;
- **lower edge** (the top of the gap that starts at 0 Hz): the first resonance. A
  finite chain's lowest pass band starts with its lowest resonance, which is what a
  reader of the spectrum calls the edge (the infinite lattice's edge is the k = 0
  root; the difference is the finite-chain bias);
- **gaps**: maximal frequency bands where the level lies ``depth_dB`` or more below
  the pass-band level (the median level of the resonances), edges interpolated
  where the level crosses that threshold; a gap narrower than ``min_width_rel``
  times its centre frequency is dropped (a damped spectrum cannot show it);
- **dip**: the deepest local minimum (prominence >= ``prominence_dB``) within
  ``window_rel`` of a frequency.

The infinite lattice's features (gaps, ZGV points, the lower edge) come from its
bands: :func:`lattice_features`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .analysis import _band_ranges, _gaps_from_ranges, find_zgv
from .bands import solve_frequencies
from .cell import BlochCell

__all__ = ["ExtractorSettings", "SpectrumFeatures", "LatticeFeatures", "spectrum_features", "level_dB",
           "resonances", "spectrum_gaps", "nearest_dip", "lattice_features", "runs"]


@dataclass(frozen=True)
class ExtractorSettings:
    """The extractor's thresholds (see the module docstring)."""

    prominence_dB: float = 3.0
    depth_dB: float = 20.0
    min_width_rel: float = 0.02
    window_rel: float = 0.15

    def __post_init__(self) -> None:
        for name in ("prominence_dB", "depth_dB", "min_width_rel", "window_rel"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"extractor {name} must be a number > 0, got {v!r}")


@dataclass(frozen=True)
class SpectrumFeatures:
    """What the extractor reads from one spectrum (frequencies in Hz)."""

    resonances_Hz: tuple
    lower_edge_Hz: float | None
    gaps_Hz: tuple  # ((lo, hi), ...), the first starting at the lowest frequency when it is in a gap
    passband_level_dB: float


@dataclass(frozen=True)
class LatticeFeatures:
    """The infinite lattice's features in one plane (frequencies in Hz)."""

    plane: str
    lower_edge_Hz: float
    gaps_Hz: tuple
    zgv_Hz: tuple


def level_dB(response) -> np.ndarray:
    """20 log10 |response|, with zeros floored 300 dB below the largest value."""
    r = np.abs(np.asarray(response, dtype=complex if np.iscomplexobj(response) else float))
    if r.size == 0 or not np.all(np.isfinite(r)):
        raise ValueError("a spectrum must be a non-empty array of finite values")
    top = r.max()
    if top <= 0:
        raise ValueError("a spectrum that is zero everywhere has no features")
    return 20 * np.log10(np.maximum(r, top * 1e-15))


def _check(f_Hz, response) -> tuple[np.ndarray, np.ndarray]:
    f = np.asarray(f_Hz, dtype=float)
    L = level_dB(response)
    if f.ndim != 1 or f.shape != L.shape or f.size < 3:
        raise ValueError(f"a spectrum needs >= 3 frequencies and one response each, got {f.shape} and {L.shape}")
    if not (np.all(np.isfinite(f)) and np.all(np.diff(f) > 0)):
        raise ValueError("spectrum frequencies must be finite and increasing")
    return f, L


def _parabola(f: np.ndarray, L: np.ndarray, i: int) -> float:
    """Vertex frequency of the parabola through samples i-1, i, i+1 (i itself at the ends)."""
    if i <= 0 or i >= f.size - 1:
        return float(f[i])
    # the vertex of the interpolating parabola, in closed form (relative to the middle sample)
    a, b = float(f[i - 1] - f[i]), float(f[i + 1] - f[i])
    ya, yb = float(L[i - 1] - L[i]), float(L[i + 1] - L[i])
    den = a * b * (a - b)
    c2 = (b * ya - a * yb) / den
    c1 = (a * a * yb - b * b * ya) / den
    if c2 == 0:
        return float(f[i])
    v = -c1 / (2 * c2)
    return float(f[i] + min(max(v, a), b))


def resonances(f_Hz, response, prominence_dB: float = 3.0) -> tuple:
    """Frequencies [Hz] of the resonance peaks (prominence >= ``prominence_dB``), ascending."""
    from scipy.signal import find_peaks

    f, L = _check(f_Hz, response)
    idx, _ = find_peaks(L, prominence=prominence_dB)
    return tuple(_parabola(f, L, int(i)) for i in idx)


def spectrum_gaps(f_Hz, response, settings: ExtractorSettings = ExtractorSettings()) -> tuple:
    """Gaps ((lo, hi) [Hz], ...): bands ``depth_dB`` below the pass-band level (the resonances' median)."""
    from scipy.signal import find_peaks

    f, L = _check(f_Hz, response)
    idx, _ = find_peaks(L, prominence=settings.prominence_dB)
    ref = float(np.median(L[idx])) if idx.size else float(L.max())
    return _below(f, L, ref - settings.depth_dB, settings.min_width_rel)


def runs(mask) -> list:
    """The (first, last) indices of each maximal run of True in a boolean array."""
    m = np.asarray(mask, dtype=bool)
    out, i = [], 0
    while i < m.size:
        if not m[i]:
            i += 1
            continue
        j = i
        while j + 1 < m.size and m[j + 1]:
            j += 1
        out.append((i, j))
        i = j + 1
    return out


def _below(f: np.ndarray, L: np.ndarray, threshold: float, min_width_rel: float) -> tuple:
    out = []
    for i, j in runs(L < threshold):
        lo = f[0] if i == 0 else _crossing(f, L, i - 1, i, threshold)
        hi = f[-1] if j == f.size - 1 else _crossing(f, L, j, j + 1, threshold)
        if i == 0 or hi - lo >= min_width_rel * 0.5 * (lo + hi):
            out.append((float(lo), float(hi)))
    return tuple(out)


def _crossing(f, L, a: int, b: int, threshold: float) -> float:
    """Where the level crosses ``threshold`` between samples a and b (linear in dB)."""
    if L[b] == L[a]:
        return float(f[a])
    t = (threshold - L[a]) / (L[b] - L[a])
    return float(f[a] + t * (f[b] - f[a]))


def nearest_dip(f_Hz, response, near_Hz: float, settings: ExtractorSettings = ExtractorSettings()) -> float | None:
    """The deepest local minimum [Hz] within ``window_rel`` of ``near_Hz`` (None when there is none)."""
    from scipy.signal import find_peaks

    f, L = _check(f_Hz, response)
    idx, props = find_peaks(-L, prominence=settings.prominence_dB)
    near = np.abs(f[idx] / near_Hz - 1) <= settings.window_rel
    if not near.any():
        return None
    cand = idx[near]
    return _parabola(f, -L, int(cand[np.argmin(L[cand])]))


def spectrum_features(f_Hz, response, settings: ExtractorSettings = ExtractorSettings()) -> SpectrumFeatures:
    """Resonances, lower edge (the first resonance), gaps and pass-band level of one spectrum."""
    from scipy.signal import find_peaks

    f, L = _check(f_Hz, response)
    idx, _ = find_peaks(L, prominence=settings.prominence_dB)
    res = tuple(_parabola(f, L, int(i)) for i in idx)
    ref = float(np.median(L[idx])) if idx.size else float(L.max())
    gaps = _below(f, L, ref - settings.depth_dB, settings.min_width_rel)
    return SpectrumFeatures(res, res[0] if res else None, gaps, ref)


def lattice_features(cell: BlochCell, plane: str = "sagittal", nk: int = 201, f_max_Hz: float | None = None,
                     min_width_rel: float = 0.0) -> LatticeFeatures:
    """Gaps, ZGV frequencies and the lower edge (the lowest frequency of the plane) of an infinite lattice.

    Gaps above ``f_max_Hz`` are left out (a gap that starts below it is kept whole),
    and gaps narrower than ``min_width_rel`` times their centre (except the one
    from 0 Hz).
    """
    # the band structure and its ZGV points once; the gaps from them as band_gaps finds them
    zgv_points = find_zgv(cell, plane, nk)
    k = np.linspace(0.0, math.pi / cell.lattice_constant, nk)
    f = solve_frequencies(cell, k, planes=[plane])[plane]
    gaps = [(float(lo), float(hi)) for lo, hi in _gaps_from_ranges(_band_ranges(f, zgv_points))]
    if f_max_Hz is not None:
        gaps = [g for g in gaps if g[0] < f_max_Hz]
    gaps = [g for g in gaps if g[0] == 0 or g[1] - g[0] >= min_width_rel * 0.5 * (g[0] + g[1])]
    zgv = tuple(sorted(z.f_Hz for z in zgv_points))
    lowest = float(f[:, 0].min())
    edge = gaps[0][1] if gaps and gaps[0][0] == 0 else lowest
    return LatticeFeatures(plane, float(edge), tuple(gaps), zgv)
