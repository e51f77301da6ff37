"""Route 1 (bead + reduced FEM magnet cell) against its limits and against route 2."""

import math

import numpy as np
import pytest
from _support import LATTICE_RTOL

from femgran.lattice.contact import paper_setup
from femgran.coupling.cells import coupled_cell, magnet_participation
from femgran.coupling.substrate import reduced_substrate
from femgran.fem.reduction import ReducedMagnet, reduce_magnet
from femgran.fem.compliance import interface_compliance
from femgran.fem.magnet import build_magnet, tall_magnet
from femgran.fem.modes import solve_modes
from femgran.lattice import analyse_dispersion, bead_chain_cell, complex_bands, finite_chain_spectrum, solve_bands

pytestmark = pytest.mark.gmsh


@pytest.fixture(scope="module")
def tall(tmp_path_factory):
    model, _ = build_magnet(tall_magnet(), cache=False)
    modes = solve_modes(model, 16)
    return model, modes, interface_compliance(model)


def test_rigid_magnet_limit_is_the_rigid_substrate_cell():
    s = paper_setup(Kt_S=2.36e6)
    rigid = ReducedMagnet(np.zeros(0), np.zeros((0, 4)), (), np.zeros(4), np.zeros(4))
    k = np.linspace(0, math.pi / s.lattice_constant, 41)
    f1 = solve_bands(coupled_cell(s, rigid), k).frequencies
    f0 = solve_bands(bead_chain_cell(s), k).frequencies
    np.testing.assert_allclose(f1, f0, rtol=LATTICE_RTOL)


def test_stiff_magnet_approaches_rigid_bands(tall):
    # scale the magnet's flexibility down 1e6: the bands tend to the rigid-substrate ones
    model, modes, ic = tall
    s = paper_setup()
    red = reduce_magnet(ic, modes, f_cutoff_Hz=40e3)
    stiff = ReducedMagnet(red.omega * 1e3, red.gains, red.planes, red.residual * 1e-6, red.static * 1e-6)
    k = np.linspace(0, math.pi / s.lattice_constant, 21)
    b = solve_bands(coupled_cell(s, stiff), k)
    low = np.sort(b.frequencies, axis=1)[:, :6]
    ref = np.sort(solve_bands(bead_chain_cell(s), k).frequencies, axis=1)
    # compare omega^2: the stiff modes (x 1e3) set the round-off scale of the eigensolver
    top2 = (b.frequencies.max()) ** 2
    np.testing.assert_allclose(low**2, ref**2, rtol=1e-5, atol=1e-14 * top2)


def test_route1_and_route2_agree_with_the_same_reduced_magnet(tall):
    model, modes, ic = tall
    s = paper_setup()
    red = reduce_magnet(ic, modes, f_cutoff_Hz=40e3)
    cell = coupled_cell(s, red)
    sub = reduced_substrate(s, red)
    a = s.lattice_constant
    for q in (0.15, 0.5, 0.85):
        k = q * math.pi / a
        b = solve_bands(cell, [k])
        for f, v in zip(b.frequencies[0], b.group_velocity[0]):
            if f > 30e3:
                continue
            roots = complex_bands(s, [f], substrate=sub).k[0]
            dk = np.min(np.abs(roots - k)) * a
            if abs(v) > 1e-3 * s.f0_Hz * a:
                assert dk < 1e-6
            else:
                # a flat (magnet-dominated) band: k(omega) is ill-conditioned there, so check
                # that route 1 at route 2's root gives back the frequency instead
                kr = roots[np.argmin(np.abs(roots - k))].real
                f_back = solve_bands(cell, [kr]).frequencies[0]
                assert np.min(np.abs(f_back - f)) / f < LATTICE_RTOL


def test_flexible_magnet_lowers_the_gap_edge_and_participates(tall):
    model, modes, ic = tall
    s = paper_setup()
    red = reduce_magnet(ic, modes, f_cutoff_Hz=40e3)
    d = analyse_dispersion(coupled_cell(s, red), nk=81)
    rigid_edge = analyse_dispersion(bead_chain_cell(s), nk=81).gaps["sagittal"][0][1]
    edge = d.gaps["sagittal"][0][1]
    assert edge < 0.6 * rigid_edge  # the tall magnet softens the substrate a lot (Hertzian contact)
    part = magnet_participation(d.bands)
    assert np.all((part >= -1e-12) & (part <= 1 + 1e-12))
    assert part.max() > 0.99  # flat magnet-dominated bands exist
    assert sorted(n for n, _ in coupled_cell(s, red).blocks()) == ["horizontal", "sagittal"]


def test_coupled_cli_json(capsys):
    import json

    from femgran.cli import main

    assert main(["coupled", "--height-mm", "20", "--mesh-size-mm", "3", "--nk", "21", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert set(r) >= {"f0_Hz", "planes", "magnet"}
    sag = r["planes"]["sagittal"]
    assert {"k_pi_over_a", "f_Hz", "gaps_Hz", "zgv", "magnet_participation"} <= set(sag)
    assert len(sag["magnet_participation"]) == len(sag["f_Hz"])


def test_short_magnet_barely_changes_the_bands():
    # the 4 mm magnet (first flexural mode ~156 kHz) changes every band below 15 kHz by < 1.5 %
    # (measured: 0.8 % with the Hertzian contact, 0.25 % with the fitted K̃_S = 2.36e6 N/m)
    from femgran.fem.magnet import short_magnet

    s = paper_setup()
    model, _ = build_magnet(short_magnet(mesh_size=1e-3), cache=False)
    red = reduce_magnet(interface_compliance(model), solve_modes(model, 6), f_cutoff_Hz=400e3)
    k = np.linspace(0, math.pi / s.lattice_constant, 41)
    fb = np.sort(solve_bands(coupled_cell(s, red), k).frequencies, axis=1)[:, :6]
    fr = np.sort(solve_bands(bead_chain_cell(s), k).frequencies, axis=1)
    low = fr < 15e3
    assert np.max(np.abs(fb[low] - fr[low]) / np.maximum(fr[low], 1.0)) < 0.015


def _match(a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance from a root of ``a`` to the nearest of ``b`` (and back), same count."""
    assert a.size == b.size
    d = np.abs(a[:, None] - b[None, :])
    return max(d.min(axis=1).max(), d.min(axis=0).max())


def test_complex_bands_of_the_coupled_cell_equal_route_2(tall):
    """Route 1's cell (bead + reduced magnet, magnet DOFs condensed at each f) against route 2
    (the bead chain on the contact in series with the same magnet's full 4 x 4 dynamic flexibility)."""
    model, modes, ic = tall
    s = paper_setup()
    a = s.lattice_constant
    red = reduce_magnet(ic, modes, f_cutoff_Hz=40e3)
    f = np.linspace(230.0, 14770.0, 20)  # 20 frequencies over the paper's range
    route1 = complex_bands(coupled_cell(s, red), f)
    route2 = complex_bands(s, f, substrate=reduced_substrate(s, red))
    worst = max(_match(k1 * a, k2 * a) for k1, k2 in zip(route1.k, route2.k))
    assert worst < 1e-6
    # condensed to the bead's DOFs: as many roots as the rigid chain has (K1 singular: 4 finite)
    rigid = complex_bands(s, f)
    assert [k.size for k in route1.k] == [k.size for k in rigid.k]


def test_finite_chain_on_coupled_cells(tall):
    """N beads each on its own reduced magnet equal N beads on the condensed dynamic substrate
    (no loss, away from resonances); the rigid-magnet limit of the coupled cell is the rigid chain."""
    model, modes, ic = tall
    s = paper_setup()
    red = reduce_magnet(ic, modes, f_cutoff_Hz=40e3)
    f = np.linspace(317.0, 9983.0, 60)
    cell = coupled_cell(s, red)
    for drive, plane in (("x", "sagittal"), ("z", "horizontal")):
        one = finite_chain_spectrum(cell, 5, f, drive=drive, loss_factor=0.0, planes=[plane])
        two = finite_chain_spectrum(s, 5, f, drive=drive, loss_factor=0.0, planes=[plane],
                                    substrate=reduced_substrate(s, red))
        for ax in one.velocity:
            np.testing.assert_allclose(one.velocity[ax], two.velocity[ax], rtol=1e-7)
    rigid = ReducedMagnet(np.zeros(0), np.zeros((0, 4)), (), np.zeros(4), np.zeros(4))
    lossy = finite_chain_spectrum(coupled_cell(s, rigid), 15, f, loss_factor=0.01)
    ref = finite_chain_spectrum(s, 15, f, loss_factor=0.01)
    for ax in "xyz":
        np.testing.assert_allclose(lossy.velocity[ax], ref.velocity[ax], rtol=LATTICE_RTOL, atol=1e-14)
