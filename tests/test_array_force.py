"""The array magnetostatics (issue 20): F and F0 of a bead chain on a magnet array, against independent truth.

Truths: the axisymmetric model (N = 1), the spherical-harmonic multipole route on magpylib's exact
cylinder field (linear beads, a gap), the induced-dipole force of a distant small sphere, the
symmetries of the array, and the Hertz radius by hand. Meshes are coarse; each tolerance is the
error the convergence runs measured at that level (docs/physics.md, "Array magnetostatics"),
with a margin, never a round-off tolerance on a computed float.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from femgran.fem.magnetostatics import BH_CURVES, MU0, array_force, bead_force, hertz_radius, multipole_array_force
from femgran.fem.magnetostatics.array import _ArrayGeometry, _solve_once

pytestmark = pytest.mark.gmsh

D, H, d = 10e-3, 42.94e-3, 15.875e-3


def test_hertz_radius_by_hand():
    # steel on steel, F = 4 N: R* = R/2, E* = E / (2 (1 - nu^2))
    R, E, nu = d / 2, 200e9, 0.3
    a = (3 * 4.0 * (R / 2) / (4 * E / (2 * (1 - nu**2)))) ** (1 / 3)
    assert hertz_radius(4.0, R, R, E, nu, E, nu) == pytest.approx(a, rel=1e-12)
    assert hertz_radius(-1.0, R, R, E, nu, E, nu) == 0.0  # a repulsive force makes no flat


def test_multipole_route_equals_the_axisymmetric_model_for_one_bead():
    """The independent route is itself checked: one linear bead, 0.5 mm gap, rigid magnet."""
    F = multipole_array_force(D, H, [0.0], [1], d, 0.5e-3, 1000.0, 1.37, lmax=14)
    ref = bead_force(D, H, bead_mu_r=1000.0, recoil_mu=1.0, gap=0.5e-3)
    # measured: 2e-5 at lmax 20, 1.5e-3 at lmax 12; the axisymmetric estimate is ~2e-5
    assert -F[0, 1] == pytest.approx(ref.F_N, rel=3e-3)
    assert abs(F[0, 0]) < 1e-6 * ref.F_N and abs(F[0, 2]) < 1e-6 * ref.F_N


def _geo(n, gap, level, **kw):
    return _ArrayGeometry(n_beads=n, Rm=D / 2, H=kw.get("H", H), Rb=d / 2, gap=gap, flat_m=kw.get("fm", 0.0),
                          flat_b=kw.get("fb", 0.0), sep=5e-6, box=kw.get("box", 3.0), level=level)


def test_one_bead_equals_the_axisymmetric_model_linear():
    """N = 1, mu_r = 100, 200 um gap: the extrapolated 3D force against the axisymmetric P2 model."""
    r = array_force(D, H, beads=1, bead_mu_r=100.0, gap=200e-6, level=1.0)
    ref = bead_force(D, H, bead_mu_r=100.0, gap=200e-6)
    err = abs(r.F_N / ref.F_N - 1)
    # the estimate must bound the true error (with the factor 2 a two-level estimate needs), and the
    # error is what the convergence runs gave at this level (< 1.5 %)
    assert err < max(2 * r.F_error_estimate_rel, 2e-3)
    assert err < 0.015
    assert r.F0_N is None and r.F0_N_per_contact == ()


@pytest.mark.slow
def test_one_bead_equals_the_axisymmetric_model_saturating():
    """N = 1, the steel-440C curve, 50 um gap: the Richardson value of levels 0.7 and 0.5 to 1e-3.

    Measured: single levels 1.5/1/0.7/0.5 are 2.6e-2, 8.8e-3, 3.5e-3, 1.6e-3 low (order ~2.4);
    the pair 0.7/0.5 extrapolates to 2.9e-4 (about 2 min on two shared cores)."""
    steel = BH_CURVES["steel-440C"]
    F = {lev: _solve_once(_geo(1, 50e-6, lev), "equal", 1.37, 1.05, steel).F[0] for lev in (0.7, 0.5)}
    rich = F[0.5] + (F[0.5] - F[0.7]) / (1.4**2 - 1)
    ref = bead_force(D, H, gap=50e-6)
    assert abs(rich / ref.F_N - 1) < 1e-3
    assert F[0.7] < F[0.5] < ref.F_N * (1 + 1e-3)  # convergence from below, as measured


def _against_multipoles(n, pol, signs, level, lmax):
    gap = 1e-3
    r = array_force(D, H, beads=n, polarity=pol, bead_mu_r=1000.0, recoil_mu=1.0, gap=gap, level=level)
    xs = (np.arange(n) - 0.5 * (n - 1)) * (d + gap)
    M = multipole_array_force(D, H, xs, signs, d, gap, 1000.0, 1.37, lmax=lmax)
    return r, -M[:, 1], np.cumsum(M[:, 0])[:-1]


def test_two_linear_beads_agree_with_the_multipole_route():
    """mu_r = 1000 beads, 1 mm gaps, alternating magnets: F and F0 of an independent method to 2 %.

    Level 0.7 is the first asymptotic pair (h, 1.5 h) for F0 (on three beads: F to 1.4e-3, F0 to 7e-4;
    at level 1 F0 is still 3 % low): the extrapolation, not the single mesh, is what must agree."""
    r, F_ref, F0_ref = _against_multipoles(2, "alternating", [1, -1], 0.7, 14)
    np.testing.assert_allclose(r.F_N_per_bead, F_ref, rtol=0.02)
    np.testing.assert_allclose(r.F0_N_per_contact, F0_ref, rtol=0.02)
    assert F0_ref[0] > 0  # alternating magnets: the beads attract
    # the estimate is of the right size: the true error is below twice it (or below 0.5 %)
    assert abs(r.F_N / F_ref[0] - 1) < max(2 * r.F_error_estimate_rel, 5e-3)
    assert abs(r.F0_N / F0_ref[0] - 1) < max(2 * r.F0_error_estimate_rel, 5e-3)


@pytest.mark.slow
def test_three_linear_beads_agree_with_the_multipole_route():
    """As above with a middle bead (about 40 s; F to 1.4e-3 and F0 to 7e-4 when measured)."""
    r, F_ref, F0_ref = _against_multipoles(3, "alternating", [-1, 1, -1], 0.7, 16)
    np.testing.assert_allclose(r.F_N_per_bead, F_ref, rtol=0.02)
    np.testing.assert_allclose(r.F0_N_per_contact, F0_ref, rtol=0.02)


def test_induced_dipole_limit_for_a_distant_bead():
    """A bead 5 diameters above the face: F = 2 pi a^3 mu0 (mu_r - 1)/(mu_r + 2) d|H0|^2/dz (< 2 % there).

    H0 is magpylib's exact field of the bare magnet on the axis."""
    import magpylib as magpy
    from scipy.spatial.transform import Rotation

    gap, mu_r = 5 * d, 1000.0
    a = d / 2
    mag = magpy.magnet.Cylinder(polarization=(0, 0, 1.37), dimension=(D, H), position=(0, H / 2, 0),
                                orientation=Rotation.from_euler("x", -90, degrees=True))
    yc, h = H + gap + a, 1e-5
    H2 = [np.sum(mag.getH([0, y, 0]) ** 2) for y in (yc - h, yc + h)]
    F_dip = -2 * math.pi * a**3 * MU0 * (mu_r - 1) / (mu_r + 2) * (H2[1] - H2[0]) / (2 * h)
    s = _solve_once(_geo(1, gap, 1.0), "equal", 1.37, 1.0, mu_r)
    # the limit is 1.8 % below the exact force here (axisymmetric model: 5.589e-5 N), one solve at
    # level 1 2.4 % above it (a far bead's force is a small difference across it): 6 % bounds both
    assert s.F[0] == pytest.approx(F_dip, rel=0.06)


def test_symmetries_of_an_equal_chain():
    """Equal polarity, 5 linear beads touching: reversing every magnet changes nothing; the interior
    beads feel the same pull; side by side the beads repel, while the end beads are pulled inwards."""
    g = _geo(5, 0.0, 2.0, fm=85e-6, fb=1e-5)
    up = _solve_once(g, "equal", 1.37, 1.05, 100.0)
    down = _solve_once(g, "equal", -1.37, 1.05, 100.0)
    np.testing.assert_allclose(down.F, up.F, rtol=1e-7)  # the same mesh, psi -> -psi: round-off only
    np.testing.assert_allclose(down.F0, up.F0, rtol=1e-7)
    # interior beads: within the coarse mesh's scatter between beads (3 %; the ends differ by 6 %)
    assert up.F[1] == pytest.approx(up.F[2], rel=0.03)
    assert up.F0[1] < 0 and up.F0[0] > 0


def test_alternating_polarity_attracts_and_flips_the_field_not_the_forces():
    """Alternating, 3 linear beads with a gap: the middle magnet reversed is the same chain mirrored in
    the field (psi -> -psi), so the forces are those of the same run; the beads attract."""
    g = _geo(3, 1e-3, 2.0)
    s = _solve_once(g, "alternating", 1.37, 1.05, 100.0)
    t = _solve_once(g, "alternating", -1.37, 1.05, 100.0)
    np.testing.assert_allclose(t.F, s.F, rtol=1e-7)
    assert np.all(s.F0 > 0)


def test_bad_input_names_the_parameter():
    with pytest.raises(ValueError, match="beads"):
        array_force(D, H, beads=0)
    with pytest.raises(ValueError, match="diameter"):
        array_force(-1.0, H)
    with pytest.raises(ValueError, match="gap"):
        array_force(D, H, gap=-1e-6)
    with pytest.raises(ValueError, match="polarity"):
        array_force(D, H, polarity="north")
    with pytest.raises(ValueError, match="pitch"):
        array_force(20e-3, H)


def test_cli_bad_input_exits_2_before_any_work(monkeypatch, capsys):
    import femgran.fem.magnetostatics.array as arr
    from femgran.cli import main

    def no_work(*a, **k):
        raise AssertionError("work started")

    monkeypatch.setattr(arr, "array_force", no_work)
    for argv in (["--diameter-mm", "0", "--height-mm", "4"], ["--diameter-mm", "10", "--height-mm", "4", "--beads", "0"],
                 ["--diameter-mm", "10", "--height-mm", "4", "--gap-um", "-1"],
                 ["--diameter-mm", "10", "--height-mm", "4", "--bead-Js-T", "-1", "--bead-mu-i", "100"],
                 ["--diameter-mm", "10", "--height-mm", "4", "--bead-Js-T", "1.3", "--bead-mu-i", "0.5"]):
        assert main(["array-force", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, err


def test_cli_json_keys(monkeypatch, capsys):
    """The --json contract, on a stand-in result (the numbers are the library's, tested above)."""
    import json

    import femgran.fem.magnetostatics.array as arr
    from femgran.cli import main
    from femgran.cli.array_force import KEYS

    seen = {}

    def fake(D, H, **kw):
        seen.update(kw, D=D, H=H)
        return arr.ArrayForceResult(
            F_N=2.0, F0_N=0.5, F_N_per_bead=(1.0, 2.0, 1.0), F0_N_per_contact=(0.5, 0.5), F_error_estimate_rel=0.01,
            F0_error_estimate_rel=0.02, polarity=kw["polarity"], beads=kw["beads"], diameter_mm=D * 1e3,
            height_mm=H * 1e3, gap_um=kw["gap"] * 1e6, flat_radius_um=(0.0, 0.0), ndof=10, timings_s={"total": 1.0},
            F_fine_N=2.0, F0_fine_N=0.5, F_coarse_N=2.0, F0_coarse_N=0.5, newton_iterations=1, method="stand-in")

    monkeypatch.setattr(arr, "array_force", fake)
    assert main(["array-force", "--diameter-mm", "8", "--height-mm", "10", "--beads", "3", "--polarity", "equal",
                 "--bead-mu-r", "100", "--gap-um", "500", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert tuple(out) == KEYS
    assert out["F_N_per_bead"] == [1.0, 2.0, 1.0] and out["F0_N_per_contact"] == [0.5, 0.5]
    assert seen["D"] == pytest.approx(8e-3) and seen["gap"] == pytest.approx(500e-6) and seen["beads"] == 3
    assert seen["polarity"] == "equal" and seen["bead_mu_r"] == 100.0
    assert main(["array-force", "--diameter-mm", "8", "--height-mm", "10", "--beads", "periodic", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["beads"] == "periodic"


def test_cli_out_writes_the_field_and_provenance(tmp_path, capsys):
    """--out: field.vtu (B per tetrahedron), field.png (|B| on z = 0) and provenance.json (the JSON result)."""
    import json

    import meshio

    from femgran.cli import main

    out = tmp_path / "run"
    assert main(["array-force", "--diameter-mm", "10", "--height-mm", "10", "--beads", "2", "--bead-mu-r", "100",
                 "--gap-um", "500", "--level", "3", "--out", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["command"] == "array-force" and prov["result"]["F_N"] == res["F_N"]
    m = meshio.read(out / "field.vtu")
    B = m.cell_data["B_T"][0]
    assert B.shape == (len(m.cells[0].data), 3) and np.all(np.isfinite(B))
    assert 0.5 < np.abs(B).max() < 2.0  # magnets of B_r = 1.37 T: |B| of order B_r, not 0 and not absurd
    assert (out / "field.png").stat().st_size > 10_000
