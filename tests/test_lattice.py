"""Bloch cell and band solver against the paper's matrices, closed forms and invariants."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from _support import LATTICE_RTOL, ROUNDOFF, omega2_sorted, paper_DH, paper_Ds
from femgran.errors import UnstableCellError
from femgran.lattice.contact import paper_setup
from femgran.lattice import (
    Body,
    ContactSpring,
    analyse_dispersion,
    assemble_cell,
    band_gaps,
    bead_chain_cell,
    find_zgv,
    fit_substrate_shear,
    lower_gap_edge_Hz,
    solve_bands,
)


def k_of_q(q, setup):
    return 2 * np.asarray(q) / setup.lattice_constant


# ----------------------------------------------------------------- structure


def test_planes_found_from_block_structure(paper):
    blocks = dict(bead_chain_cell(paper).blocks())
    assert sorted(blocks) == ["horizontal", "sagittal"]
    assert list(blocks["sagittal"]) == [0, 1, 5]  # u_x, u_y, phi_z
    assert list(blocks["horizontal"]) == [2, 3, 4]  # u_z, phi_x, phi_y


def test_planes_survive_zero_shear_coupling(paper):
    # with Kt_S = 0 the stiffness values decouple u_x, but the contact geometry does not
    blocks = dict(bead_chain_cell(paper.with_eta2(0.0)).blocks())
    assert sorted(blocks) == ["horizontal", "sagittal"]


def test_stiffness_hermitian_and_mass_positive(paper):
    cell = bead_chain_cell(paper)
    K = cell.stiffness(np.linspace(-300, 300, 17))
    assert np.abs(K - K.conj().transpose(0, 2, 1)).max() <= 1e-15 * np.abs(K).max()
    assert np.all(cell.mass > 0)


# ----------------------------------------------------------------- against the paper


@pytest.mark.parametrize("eta2", [0.0, 0.72, 1.60, 4.56])
def test_eigenvalues_equal_paper_matrices(paper, eta2):
    s = paper.with_eta2(eta2)
    q = np.linspace(0, math.pi / 2, 41)
    b = solve_bands(bead_chain_cell(s), k_of_q(q, s))
    ours_s = omega2_sorted(b, "sagittal", s.omega0)
    ours_h = omega2_sorted(b, "horizontal", s.omega0)
    for i, qi in enumerate(q):
        ref_s = np.sort(np.linalg.eigvals(-paper_Ds(qi, s.eta1, s.eta2, s.eta3, s.p)).real)
        ref_h = np.sort(np.linalg.eigvals(-paper_DH(qi, s.eta2, s.eta4, s.eta5, s.p)).real)
        scale = max(ref_s.max(), ref_h.max())
        np.testing.assert_allclose(ours_s[i], ref_s, rtol=LATTICE_RTOL, atol=LATTICE_RTOL * scale)
        np.testing.assert_allclose(ours_h[i], ref_h, rtol=LATTICE_RTOL, atol=LATTICE_RTOL * scale)


def _small_root(b, c):
    """Smaller root of x^2 - b x + c = 0 without cancellation."""
    return 2 * c / (b + math.sqrt(b * b - 4 * c))


def closed_forms(s):
    """The paper's k = 0 and k = pi/a values of Omega^2, sagittal k = 0 corrected.

    The sagittal k = 0 pair comes from the (u_x, Phi_z) block of -D^s at q = 0,
    [[eta2, -eta2], [-eta2 p, 4p + eta2 p]]: trace b0 = 4p + eta2 (1 + p),
    determinant c0 = 4 p eta2 (the paper prints the k = pi/a pair here instead).
    """
    e1, e2, e3, e4, e5, p = s.eta1, s.eta2, s.eta3, s.eta4, s.eta5, s.p
    b0, c0 = 4 * p + e2 * (1 + p), 4 * p * e2
    bpi, cpi = 4 * e1 + e2 * (1 + p), 4 * e1 * e2 * p
    bh = 4 * e4 * p + e2 * (1 + p) + 4
    ch = 4 * p * (4 * e4 + e2 + e2 * e4)
    sag0 = [e3, _small_root(b0, c0), b0 - _small_root(b0, c0)]
    sagpi = [4 + e3, _small_root(bpi, cpi), bpi - _small_root(bpi, cpi)]
    hor0 = [0.0, e2 * (1 + p), p * (4 + e5)]
    horpi = [e5 * p, _small_root(bh, ch), bh - _small_root(bh, ch)]
    return sorted(sag0), sorted(sagpi), sorted(hor0), sorted(horpi)


def assert_closed_forms(s, rtol):
    b = solve_bands(bead_chain_cell(s), [0.0, math.pi / s.lattice_constant], connect=False)
    sag0, sagpi, hor0, horpi = closed_forms(s)
    os_ = omega2_sorted(b, "sagittal", s.omega0)
    oh = omega2_sorted(b, "horizontal", s.omega0)
    for got, want in ((os_[0], sag0), (os_[1], sagpi), (oh[0], hor0), (oh[1], horpi)):
        for g, w in zip(got, want):
            if w == 0.0:
                assert abs(g) <= rtol * max(want)
            else:
                assert g == pytest.approx(w, rel=rtol)


@pytest.mark.parametrize("eta2", [0.0, 0.72, 1.60, 2.86, 4.56])
def test_closed_forms_paper(paper, eta2):
    assert_closed_forms(paper.with_eta2(eta2), LATTICE_RTOL)


def test_printed_sagittal_k0_formula_is_the_zone_edge_one(paper):
    # the printed k = 0 root (4 eta1 form) is 5742 Hz: the top of branch 1 at k = pi/a
    s = paper
    bpi, cpi = 4 * s.eta1 + s.eta2 * (1 + s.p), 4 * s.eta1 * s.eta2 * s.p
    f_printed = s.f0_Hz * math.sqrt(_small_root(bpi, cpi))
    assert f_printed == pytest.approx(5742, abs=10)
    assert lower_gap_edge_Hz(s) == pytest.approx(3880, abs=10)


@pytest.mark.parametrize("eta4", [8.18e-5, 1e-5, 1e-8])
@pytest.mark.parametrize("eta2", [1e-6, 1.60, 1e2, 1e4])
def test_closed_forms_stiff_and_extreme(paper, eta4, eta2):
    s = paper.with_substrate(K_T=eta4 * paper.K_S * paper.radius**2).with_eta2(eta2)
    assert_closed_forms(s, LATTICE_RTOL)


def test_zero_substrate_shear_gives_zero_branch_without_nan(paper):
    s = paper.with_eta2(0.0)
    d = analyse_dispersion(bead_chain_cell(s), nk=65)
    b = d.bands
    assert np.all(np.isfinite(b.frequencies)) and np.all(np.isfinite(b.group_velocity))
    sag = b.in_plane("sagittal")
    assert sag.frequencies[0, 0] == 0.0
    # the decoupled longitudinal branch is the monatomic chain: 2 sqrt(K_N/m) |sin(ka/2)|
    f_L = 2 * math.sqrt(s.K_N / s.mass) * np.abs(np.sin(b.k * s.lattice_constant / 2)) / (2 * math.pi)
    assert np.any(np.isclose(sag.frequencies, f_L[:, None], rtol=LATTICE_RTOL, atol=1e-9), axis=1).all()
    assert lower_gap_edge_Hz(s) == 0.0


# ----------------------------------------------------------------- paper's numbers


def test_hertz_gap_edge(paper):
    d = analyse_dispersion(bead_chain_cell(paper))
    lo, hi = d.gaps["sagittal"][0]
    assert lo == 0.0 and hi == pytest.approx(3880, abs=10)


def test_fitted_shear_gaps_and_zgv(paper):
    s = paper.with_substrate(Kt_S=2.36e6)
    d = analyse_dispersion(bead_chain_cell(s))
    gaps = d.gaps["sagittal"]
    assert len(gaps) == 3
    for (lo, hi), (want_lo, want_hi) in zip(gaps, [(0, 1870), (4590, 4960), (8400, 8970)]):
        assert lo == pytest.approx(want_lo, abs=15) and hi == pytest.approx(want_hi, abs=15)
    near = [z for z in d.zgv["sagittal"] if 0.37 <= z.k_pi_over_a <= 0.41]
    assert len(near) == 1 and near[0].f_Hz == pytest.approx(4600, abs=50)


def test_fit_shear_recovers_paper_value(paper):
    kts = fit_substrate_shear(1870.0, paper)
    assert kts == pytest.approx(2.36e6, rel=0.01)
    assert lower_gap_edge_Hz(paper.with_substrate(Kt_S=kts)) == pytest.approx(1870.0, rel=LATTICE_RTOL)


@pytest.mark.parametrize("eta2, k_lo, k_hi", [(4.56, 0.25, 0.27), (0.72, 0.45, 0.55)])
def test_zgv_paper(paper, eta2, k_lo, k_hi):
    z = [z for z in find_zgv(bead_chain_cell(paper.with_eta2(eta2)), "sagittal") if z.band == 0]
    assert len(z) == 1 and k_lo <= z[0].k_pi_over_a <= k_hi


def test_zgv_is_a_true_extremum(paper):
    s = paper.with_substrate(Kt_S=2.36e6)
    cell = bead_chain_cell(s)
    for z in find_zgv(cell, "sagittal"):
        dk = 1e-3 * math.pi / s.lattice_constant
        f = solve_bands(cell, [z.k - dk, z.k, z.k + dk]).in_plane("sagittal").frequencies[:, z.band]
        assert f[1] == pytest.approx(z.f_Hz, rel=LATTICE_RTOL)
        assert (f[1] - f[0]) * (f[1] - f[2]) > 0  # same side: max or min
        v = solve_bands(cell, [z.k]).in_plane("sagittal").group_velocity[0, z.band]
        assert abs(v) < 1e-6


def test_degenerate_at_zone_edge_for_eta2_072(paper):
    # eta2 = 0.72: two sagittal branches meet at k = pi/a (the paper's case b)
    s = paper.with_eta2(0.72)
    f = solve_bands(bead_chain_cell(s), [math.pi / s.lattice_constant]).in_plane("sagittal").frequencies[0]
    assert np.min(np.diff(f)) / f.max() < 2e-3


# ----------------------------------------------------------------- invariants


def test_group_velocity_matches_finite_difference(paper):
    s = paper.with_substrate(Kt_S=2.36e6)
    cell = bead_chain_cell(s)
    k = np.linspace(0.05, 0.95, 19) * math.pi / s.lattice_constant
    h = 1e-6 / s.lattice_constant
    b = solve_bands(cell, k, connect=False)
    fp = solve_bands(cell, k + h, connect=False).frequencies
    fm = solve_bands(cell, k - h, connect=False).frequencies
    v_fd = 2 * math.pi * (fp - fm) / (2 * h)
    np.testing.assert_allclose(b.group_velocity, v_fd, rtol=1e-5, atol=1e-6 * np.abs(v_fd).max())


def test_bands_even_in_k(paper):
    cell = bead_chain_cell(paper)
    k = np.linspace(0, 1, 23) * math.pi / paper.lattice_constant
    fp = solve_bands(cell, k).frequencies
    fm = solve_bands(cell, -k).frequencies
    np.testing.assert_allclose(fp, fm, rtol=LATTICE_RTOL)
    vp = solve_bands(cell, k).group_velocity
    vm = solve_bands(cell, -k).group_velocity
    np.testing.assert_allclose(vp, -vm, atol=1e-9 * np.abs(vp).max())


def test_eigenvectors_mass_normalised_and_complete(paper):
    cell = bead_chain_cell(paper)
    k = np.linspace(0, math.pi / paper.lattice_constant, 11)
    b = solve_bands(cell, k)
    M = np.diag(cell.mass)
    K = cell.stiffness(k)
    for i in range(k.size):
        V = b.eigenvectors[i]
        np.testing.assert_allclose(V.conj().T @ M @ V, np.eye(6), atol=ROUNDOFF)
        w2 = (2 * math.pi * b.frequencies[i]) ** 2
        np.testing.assert_allclose(V.conj().T @ K[i] @ V, np.diag(w2), atol=1e-9 * w2.max())
    np.testing.assert_allclose(b.polarisation.sum(axis=1), 1.0, rtol=ROUNDOFF)


def _doubled_cell(s):
    R = s.radius
    beads = [Body(f"bead{i}", s.mass, (s.inertia,) * 3) for i in range(2)]
    x = (1.0, 0.0, 0.0)
    springs = [
        ContactSpring(0, 1, (R, 0, 0), (-R, 0, 0), x, s.K_N, s.K_S, s.K_T, cell_offset=0),
        ContactSpring(1, 0, (R, 0, 0), (-R, 0, 0), x, s.K_N, s.K_S, s.K_T, cell_offset=1),
    ] + [ContactSpring(i, None, (0, -R, 0), (0, 0, 0), (0, 1, 0), s.Kt_N, s.Kt_S, s.Kt_T) for i in range(2)]
    return assemble_cell(beads, springs, 2 * s.lattice_constant)


def test_doubled_cell_folds_bands(paper):
    s = paper.with_substrate(Kt_S=2.36e6)
    K = np.linspace(0, math.pi / (2 * s.lattice_constant), 13)
    big = np.sort(solve_bands(_doubled_cell(s), K).frequencies, axis=1)
    one = solve_bands(bead_chain_cell(s), np.concatenate([K, K + math.pi / s.lattice_constant]))
    f1 = one.frequencies
    ref = np.sort(np.concatenate([f1[: K.size], f1[K.size:]], axis=1), axis=1)
    # compare omega^2 (what the eigensolver delivers to round-off of its norm)
    np.testing.assert_allclose(big**2, ref**2, rtol=LATTICE_RTOL, atol=LATTICE_RTOL * (ref**2).max())


def test_monatomic_chain_analytic():
    # point-like beads with only normal springs: omega = 2 sqrt(K/m) |sin(ka/2)|, v = a sqrt(K/m) cos(ka/2)
    m, K, a = 0.3, 2.0e6, 0.01
    body = Body("m", m, (1e-6, 1e-6, 1e-6))
    cell = assemble_cell([body], [ContactSpring(0, 0, (a / 2, 0, 0), (-a / 2, 0, 0), (1, 0, 0), K, 0.0, 0.0, 1)], a)
    k = np.linspace(0.01, math.pi / a, 50)
    b = solve_bands(cell, k)
    col = int(np.argmax(b.polarisation[5, 0]))  # the u_x band
    w0 = math.sqrt(K / m)
    ux = b.frequencies[:, col]
    np.testing.assert_allclose(2 * math.pi * ux, 2 * w0 * np.sin(k * a / 2), rtol=LATTICE_RTOL)
    np.testing.assert_allclose(b.group_velocity[:, col], a * w0 * np.cos(k * a / 2), rtol=1e-9, atol=1e-9)


def test_general_cell_without_real_gauge_matches_dense_eigh():
    # a tilted inter-cell normal couples u_x and u_y both symmetrically and
    # antisymmetrically: no real gauge, the complex path is used
    body = Body("b", 0.02, (1e-6, 2e-6, 3e-6))
    n = (1.0, 0.7, 0.2)
    springs = [ContactSpring(0, 0, (0.004, 0.001, 0), (-0.004, 0.002, 0), n, 1e7, 4e6, 0.05, 1),
               ContactSpring(0, None, (0, -0.004, 0), (0, 0, 0), (0, 1, 0.3), 1e7, 3e6, 0.1)]
    cell = assemble_cell([body], springs, 0.008)
    k = np.linspace(-400, 400, 9)
    b = solve_bands(cell, k)
    w = 1 / np.sqrt(cell.mass)
    A = w[None, :, None] * cell.stiffness(k) * w[None, None, :]
    ref = np.sqrt(np.clip(np.linalg.eigvalsh(A), 0, None)) / (2 * math.pi)
    np.testing.assert_allclose(b.sorted_frequencies(), ref, rtol=LATTICE_RTOL, atol=LATTICE_RTOL * ref.max())


def test_connection_follows_true_crossing(paper):
    # eta2 = 0: the uncoupled longitudinal branch crosses the TR branches; tracking
    # by overlap keeps it a pure u_x band
    s = paper.with_eta2(0.0)
    b = solve_bands(bead_chain_cell(s), np.linspace(0, math.pi / s.lattice_constant, 201)).in_plane("sagittal")
    pol = np.take_along_axis(b.polarisation, b.connection[:, None, :], axis=2)
    ux_band = int(np.argmax(pol[1, 0]))
    assert np.all(pol[1:, 0, ux_band] > 1 - ROUNDOFF)  # decoupled: exactly pure


def test_unstable_cell_is_an_error(paper):
    s = paper.with_substrate(Kt_N=0.0)
    cell = bead_chain_cell(s)
    bad = dataclasses.replace(cell, K0=cell.K0 - np.diag([0, 3e7, 0, 0, 0, 0]))
    # a failed computation, not bad input: the CLI exits 1 for it
    with pytest.raises(UnstableCellError, match="unstable in block 'sagittal'"):
        solve_bands(bad, [0.0])
    assert not issubclass(UnstableCellError, ValueError)


def test_bad_inputs(paper):
    cell = bead_chain_cell(paper)
    with pytest.raises(ValueError, match="k must be finite"):
        solve_bands(cell, [0.0, float("nan")])
    with pytest.raises(ValueError, match="gap edge"):
        fit_substrate_shear(-5.0, paper)
    with pytest.raises(ValueError, match="cannot be reached"):
        fit_substrate_shear(9000.0, paper)
    with pytest.raises(ValueError, match="plane"):
        band_gaps(cell, "vertical")
    with pytest.raises(ValueError, match="K_S"):
        ContactSpring(0, None, (0, 0, 0), (0, 0, 0), (0, 1, 0), 1.0, -1.0, 0.0)


# ----------------------------------------------------------------- property-based


physical = st.fixed_dictionaries({
    "F0": st.floats(0.1, 100.0), "F": st.floats(0.1, 100.0),
    "bead_diameter": st.floats(1e-3, 0.1), "p": st.floats(1.0, 5.0),
    "Kt_S": st.one_of(st.just(0.0), st.floats(1e3, 1e9)),
})


@settings(max_examples=60, deadline=None)
@given(params=physical, q=st.floats(0.0, math.pi / 2))
def test_property_hermitian_real_nonnegative_closed_forms(params, q):
    s = paper_setup(**params)
    cell = bead_chain_cell(s)
    k = 2 * q / s.lattice_constant
    K = cell.stiffness([k])[0]
    assert np.allclose(K, K.conj().T, rtol=0, atol=1e-14 * np.abs(K).max())
    b = solve_bands(cell, [k])
    assert np.all(np.isfinite(b.frequencies)) and np.all(b.frequencies >= 0)
    assert np.all(np.isfinite(b.group_velocity))
    assert_closed_forms(s, LATTICE_RTOL)


def test_substrate_matrix_equals_general_contact(paper):
    from femgran.lattice import contact_stiffness_matrix, substrate_stiffness_matrix

    R = paper.radius
    general = contact_stiffness_matrix((0, -R, 0), (0, 0, 0), (0, 1, 0), paper.Kt_N, paper.Kt_S, paper.Kt_T)[:6, :6]
    from femgran.lattice import SubstrateStiffness

    sub = SubstrateStiffness.isotropic(paper.Kt_S, paper.Kt_N, paper.Kt_T)
    np.testing.assert_allclose(substrate_stiffness_matrix(R, sub), general, rtol=1e-14,
                               atol=1e-14 * np.abs(general).max())


def test_one_plane_solves_equal_the_full_ones(paper):
    """The planes decouple: solving one alone gives the full solve's numbers."""
    from femgran.lattice import bead_chain_cell, complex_bands, solve_bands

    s = paper.with_substrate(Kt_S=2.36e6)
    k = np.linspace(0.0, np.pi / s.lattice_constant, 31)
    full = solve_bands(bead_chain_cell(s), k)
    for p in ("sagittal", "horizontal"):
        one = solve_bands(bead_chain_cell(s), k, planes=[p])
        assert one.plane_names == (p,)
        np.testing.assert_allclose(one.frequencies, full.in_plane(p).frequencies, rtol=LATTICE_RTOL)
    f = np.linspace(100.0, 15000.0, 60)
    A = complex_bands(s, f)
    B, C = complex_bands(s, f, planes=["sagittal"]), complex_bands(s, f, planes=["horizontal"])
    for x, y, z in zip(A.k, B.k, C.k):
        both = np.concatenate([y, z])
        assert len(x) == len(both)
        assert np.abs(both[:, None] - x[None, :]).min(axis=0).max() * s.lattice_constant < 1e-8
    with pytest.raises(ValueError, match="plane"):
        solve_bands(bead_chain_cell(s), k, planes=["vertical"])
