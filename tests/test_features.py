"""The feature extractor (femgran.lattice.features) on spectra whose features are known by construction."""

import numpy as np
import pytest

from femgran import paper
from femgran.lattice import bead_chain_cell, paper_setup
from femgran.lattice.features import (
    ExtractorSettings,
    lattice_features,
    nearest_dip,
    resonances,
    spectrum_features,
    spectrum_gaps,
)


def synthetic(f, peaks, gaps, floor=1e-4):
    """Lorentzian resonances (loss 0.01) in the pass bands; the level drops by 60 dB inside ``gaps``."""
    v = np.full(f.size, floor)
    for p in peaks:
        v += 1.0 / np.abs(1 - (f / p) ** 2 + 0.01j)
    for lo, hi in gaps:
        v[(f > lo) & (f < hi)] *= 1e-3
    return v


F = np.linspace(100.0, 15000.0, 3001)
PEAKS = list(np.arange(2000.0, 4401.0, 200.0)) + list(np.arange(5300.0, 8201.0, 200.0)) + \
    list(np.arange(9200.0, 11001.0, 200.0))
GAPS = [(0.0, 1900.0), (4500.0, 5200.0), (8300.0, 9100.0)]


def test_first_resonance_is_the_planted_one_to_a_fraction_of_the_step():
    res = resonances(F, synthetic(F, PEAKS, GAPS))
    assert res[0] == pytest.approx(2000.0, abs=0.5)  # step 5 Hz; the parabola finds the vertex
    assert res[1] == pytest.approx(2200.0, abs=0.5)
    feats = spectrum_features(F, synthetic(F, PEAKS, GAPS))
    assert feats.lower_edge_Hz == pytest.approx(2000.0, abs=0.5)


def test_gaps_are_the_planted_ones():
    gaps = spectrum_gaps(F, synthetic(F, PEAKS, GAPS), ExtractorSettings(depth_dB=20.0))
    # the first gap starts at the lowest frequency; its top is where the level recovers
    assert gaps[0][0] == F[0]
    assert gaps[0][1] == pytest.approx(1900.0, abs=10)
    inner = [g for g in gaps if 4000 < g[0] < 9500]
    assert len(inner) == 2
    for (lo, hi), (plo, phi) in zip(inner, GAPS[1:]):
        assert lo == pytest.approx(plo, abs=60) and hi == pytest.approx(phi, abs=60)
    assert gaps[-1][1] == 15000.0 and gaps[-1][0] > 11000.0  # above the top band


def test_narrow_gap_below_min_width_is_dropped():
    v = synthetic(F, PEAKS, GAPS + [(6400.0, 6450.0)])
    kept = spectrum_gaps(F, v, ExtractorSettings(min_width_rel=0.02))
    assert not any(6300 < g[0] < 6500 for g in kept)
    assert any(6300 < g[0] < 6500 for g in spectrum_gaps(F, v, ExtractorSettings(min_width_rel=1e-3)))


def test_dip_is_the_deepest_minimum_in_the_window():
    f = np.linspace(4000.0, 5200.0, 601)
    v = 1.0 + 0.0 * f
    v -= 0.9 * np.exp(-(((f - 4570.0) / 20.0) ** 2))
    v -= 0.5 * np.exp(-(((f - 4300.0) / 20.0) ** 2))
    assert nearest_dip(f, v, 4600.0) == pytest.approx(4570.0, abs=0.5)
    assert nearest_dip(f, v, 4600.0, ExtractorSettings(window_rel=0.005)) is None


@pytest.mark.parametrize("bad", [np.array([1.0, np.nan, 2.0]), np.zeros(5)])
def test_bad_spectra_are_refused(bad):
    with pytest.raises(ValueError):
        resonances(np.arange(1.0, bad.size + 1), bad)


def test_lattice_gaps_of_the_papers_fit_are_the_paper_module_values():
    """The three sagittal gaps femgran.paper states for the paper's fitted rigid model, recomputed."""
    cell = bead_chain_cell(paper_setup().with_substrate(Kt_S=paper.FITTED_KT_S_N_PER_M))
    lf = lattice_features(cell, f_max_Hz=15000.0)
    assert len(lf.gaps_Hz) == paper.SAGITTAL_GAP_COUNT
    for (lo, hi), (plo, phi) in zip(lf.gaps_Hz, paper.FITTED_MODEL_GAPS_HZ):
        assert lo == pytest.approx(plo, abs=1.0) and hi == pytest.approx(phi, abs=1.0)
    # the second gap is bounded by two ZGV points (the paper's dip near the ZGV)
    assert lf.zgv_Hz[0] == pytest.approx(lf.gaps_Hz[1][0], rel=1e-9)
    assert lf.lower_edge_Hz == pytest.approx(lf.gaps_Hz[0][1])
