"""The magnet's pull on its bead (femgran.fem.magnetostatics) against independent truths.

Closed forms (the cylinder's on-axis field, a sphere in a uniform field, the induced-dipole
force), magpylib's exact cylinder field, virtual work against the Maxwell stress, mesh and
domain convergence. gmsh meshes every case; the slowest single test takes a few seconds.
"""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from femgran.cli import force as force_cli  # noqa: E402
from femgran.cli._options import Parser  # noqa: E402
from femgran.fem.magnetostatics import (  # noqa: E402
    BH_CURVES, MU0, FrohlichCurve, bead_force, magnet_field, sphere_in_uniform_field,
)

pytestmark = pytest.mark.gmsh

D, H_TALL, BR = 10e-3, 42.94e-3, 1.37
R, A_BEAD = D / 2, 15.875e-3 / 2


def bz_axis(z, H, Br=BR):
    """Exact on-axis B_z of a uniformly magnetised cylinder (μ_rec = 1), z from its top face."""
    return Br / 2 * ((z + H) / np.hypot(R, z + H) - z / np.hypot(R, z))


def dbz_axis(z, H, Br=BR):
    return Br / 2 * (R**2 / np.hypot(R, z + H) ** 3 - R**2 / np.hypot(R, z) ** 3)


def test_frohlich_curve_is_consistent():
    c = BH_CURVES["steel-440C"]
    b = np.linspace(1e-4, 2.5, 400)
    nu, dH = c.nu(b)
    H = nu * b
    J = c.Js_T * H / (H + c.Ha)
    assert np.allclose(MU0 * H + J, b, rtol=1e-12)  # H(B) inverts B(H)
    assert c.nu(np.array([0.0]))[0][0] == pytest.approx(1 / (MU0 * c.mu_i), rel=1e-12)
    h = 1e-6
    assert np.allclose((c.energy(b + h) - c.energy(b - h)) / (2 * h), H, rtol=1e-6)  # dW/dB = H
    assert np.allclose(dH, (c.nu(b + h)[0] * (b + h) - c.nu(b - h)[0] * (b - h)) / (2 * h), rtol=1e-6)
    assert np.all(np.diff(H) > 0) and J[-1] < c.Js_T  # monotone, saturating


@pytest.mark.parametrize("H", [H_TALL, 4e-3])
def test_on_axis_field_matches_the_closed_form(H):
    z = np.array([0.5, 1, 2, 3, 5]) * R
    res = magnet_field(D, H, np.column_stack([np.zeros_like(z), H + z]), Br_T=BR, recoil_mu=1.0)
    err = np.abs(res.B_T[:, 1] / bz_axis(z, H) - 1)
    assert err.max() < 1e-4, err
    assert np.abs(res.B_T[:, 0]).max() < 1e-12  # B_r vanishes on the axis


def test_off_axis_field_matches_magpylib():
    import magpylib as magpy

    cyl = magpy.magnet.Cylinder(polarization=(0, 0, BR), dimension=(D, H_TALL), position=(0, 0, H_TALL / 2))
    pts = np.array([[0.5 * R, H_TALL + 0.5 * R], [2 * R, H_TALL + R], [2 * R, H_TALL / 2], [1.5 * R, -R],
                    [3 * R, H_TALL + 3 * R], [1.2 * R, 0.9 * H_TALL]])
    ref = cyl.getB(np.column_stack([pts[:, 0], np.zeros(len(pts)), pts[:, 1]]))[:, [0, 2]]
    B = magnet_field(D, H_TALL, pts, Br_T=BR, recoil_mu=1.0).B_T
    err = np.linalg.norm(B - ref, axis=1) / np.linalg.norm(ref, axis=1)
    assert err.max() < 1e-3, err


@pytest.mark.parametrize("mu_r", [10.0, 1000.0])
def test_linear_sphere_in_a_uniform_field(mu_r):
    a, B0 = A_BEAD, 0.5
    inside = np.array([[0, 0], [0.5 * a, 0.2 * a], [0.3 * a, -0.6 * a], [0.7 * a, 0.5 * a]])
    outside = np.array([[0, 1.5 * a], [1.3 * a, 0.4 * a]])
    res = sphere_in_uniform_field(2 * a, mu_r, B0, np.vstack([inside, outside]))
    H_in = res.B_T[:4] / (MU0 * mu_r)
    assert np.allclose(H_in[:, 1] / (3 * B0 / MU0 / (mu_r + 2)), 1, atol=1e-3)
    assert np.abs(H_in[:, 0]).max() < 1e-3 * B0 / MU0 / (mu_r + 2)
    # outside: the applied field plus the dipole m = 4π a³ K H0, K = (μ_r - 1)/(μ_r + 2)
    K, rho = (mu_r - 1) / (mu_r + 2), np.hypot(*outside.T)
    c = outside[:, 1] / rho
    exact = B0 * np.column_stack([3 * K * (a / rho) ** 3 * c * outside[:, 0] / rho,
                                  1 + K * (a / rho) ** 3 * (3 * c**2 - 1)])
    assert np.abs(res.B_T[4:] - exact).max() < 1e-3 * B0


def test_far_bead_approaches_the_induced_dipole_force():
    mu_r, diam = 100.0, 2 * A_BEAD
    K, rel, z = (mu_r - 1) / (mu_r + 2), [], []
    for gap in (1 * diam, 2.5 * diam, 5 * diam):
        r = bead_force(D, H_TALL, Br_T=BR, recoil_mu=1.0, bead_mu_r=mu_r, gap=gap, cross_check=True)
        zc = gap + A_BEAD  # the sphere's centre above the face
        F_dip = 2 * math.pi * A_BEAD**3 * K / MU0 * (-2 * bz_axis(zc, H_TALL) * dbz_axis(zc, H_TALL))
        rel.append(r.F_N / F_dip - 1)
        z.append(zc)
        assert r.F_virtual_work_N == pytest.approx(r.F_N, rel=1e-2)  # virtual work = Maxwell stress
        assert r.F_error_estimate_rel < 0.1 * abs(rel[-1])  # the FEM resolves the deviation it measures
    assert 0 < rel[2] < 0.02, rel
    for i in range(2):  # the finite-size correction falls like (a/z)²
        assert rel[i] / rel[i + 1] == pytest.approx((z[i + 1] / z[i]) ** 2, rel=0.2), rel


@pytest.fixture(scope="module")
def contact():
    return bead_force(D, H_TALL, bead_mu_r=100.0, gap=0.0, cross_check=True)


def test_contact_is_the_limit_of_small_gaps(contact):
    F = np.array(contact.F_at_gaps_N)
    g = np.array(contact.gaps_solved_um)
    assert g.tolist() == [20.0, 10.0, 5.0] and np.all(np.diff(F) > 0)  # closer pulls harder
    assert (F[1] - F[0]) / (F[2] - F[1]) == pytest.approx(2.0, rel=0.1)  # F(g) ≈ F0 - c g: linear trend
    assert F[2] < contact.F_N < F[2] + 1.2 * (F[2] - F[1])
    assert contact.gap_um == 0.0 and 0 < contact.F_error_estimate_rel < 1e-3
    assert contact.F_virtual_work_N == pytest.approx(contact.F_N, rel=1e-2)
    assert contact.B_face_center_T > 2 * bz_axis(0.0, H_TALL)  # the bead concentrates the flux (bare: 0.68 T)


@pytest.mark.slow
def test_extrapolated_contact_matches_a_direct_solve_at_a_tiny_gap(contact):
    near = bead_force(D, H_TALL, bead_mu_r=100.0, gap=0.2e-6)  # 25x below the smallest gap used
    slope = (contact.F_at_gaps_N[2] - contact.F_at_gaps_N[1]) / 5e-6
    assert near.F_N < contact.F_N
    assert contact.F_N - near.F_N == pytest.approx(slope * 0.2e-6, rel=0.5, abs=2e-5 * contact.F_N)


def test_error_estimate_bounds_the_error_of_a_finer_mesh():
    r = bead_force(D, H_TALL, bead_mu_r=100.0, gap=50e-6)
    ref = bead_force(D, H_TALL, bead_mu_r=100.0, gap=50e-6, level=0.5)
    assert abs(r.F_N - ref.F_N) <= r.F_error_estimate_rel * r.F_N
    assert r.F_error_estimate_rel < 1e-3 and ref.ndof > 2.5 * r.ndof


def test_kelvin_exterior_makes_the_domain_size_irrelevant():
    F = [bead_force(D, 4e-3, bead_mu_r=100.0, gap=50e-6, air_radius=rad).F_N for rad in (0.03, 0.06)]
    assert F[1] == pytest.approx(F[0], rel=1e-4)


def test_saturating_bead_pulls_less_than_its_initial_permeability():
    curve = BH_CURVES["steel-440C"]
    sat = bead_force(D, H_TALL, gap=25e-6, cross_check=True)
    lin = bead_force(D, H_TALL, bead_mu_r=curve.mu_i, gap=25e-6)
    soft = bead_force(D, H_TALL, gap=25e-6, bead_bh=FrohlichCurve(Js_T=0.8, mu_i=curve.mu_i))
    assert soft.F_N < sat.F_N < lin.F_N  # lower saturation, less pull
    assert sat.F_virtual_work_N == pytest.approx(sat.F_N, rel=1e-2)
    assert sat.B_face_center_T < lin.B_face_center_T


@pytest.mark.parametrize("kw, name", [
    ({"Br_T": 0.0}, "Br_T"), ({"Br_T": float("nan")}, "Br_T"), ({"recoil_mu": 0.9}, "recoil_mu"),
    ({"bead_mu_r": 0.5}, "bead_mu_r"), ({"gap": -1e-6}, "gap"), ({"bead_diameter": -1.0}, "bead_diameter"),
    ({"bead_bh": "wood"}, "bead_bh"), ({"bead_bh": FrohlichCurve(Js_T=1.0, mu_i=0.5)}, "mu_i"),
    ({"air_radius": 0.01}, "air_radius"), ({"contact_gaps": (1e-5, 1e-5, 2e-5)}, "contact_gaps"),
])
def test_bad_input_names_the_parameter(kw, name):
    with pytest.raises(ValueError, match=name):
        bead_force(D, H_TALL, **kw)


def test_bad_geometry_names_the_parameter():
    for args, name in (((0.0, H_TALL), "diameter"), ((D, -1.0), "height"), ((D, float("inf")), "height")):
        with pytest.raises(ValueError, match=name):
            bead_force(*args)
    with pytest.raises(ValueError, match="points"):
        magnet_field(D, H_TALL, [[-1e-3, 0.0]])


def _parse(argv):
    p = Parser(prog="femgran")
    sub = p.add_subparsers(dest="command")
    force_cli.register(sub)
    return p.parse_args(argv)


def test_force_command_json_contract(tmp_path):
    args = _parse(["force", "--diameter-mm", "10", "--height-mm", "4", "--bead-mu-r", "100", "--gap-um", "50",
                   "--json"])
    args.out = None
    r = args.func(args)
    assert set(r) == {"F_N", "F_error_estimate_rel", "gap_um", "B_face_center_T", "method", "ndof", "timings_s"}
    direct = bead_force(10e-3, 4e-3, bead_mu_r=100.0, gap=50e-6)
    assert r["F_N"] == pytest.approx(direct.F_N, rel=1e-9) and r["gap_um"] == 50.0
    args = _parse(["force", "--diameter-mm", "10", "--height-mm", "4", "--bead-mu-r", "100", "--gap-um", "50",
                   "--json"])
    args.out = tmp_path
    args.func(args)
    assert {"field.vtu", "field.png", "provenance.json"} <= {p.name for p in tmp_path.iterdir()}
    import meshio

    m = meshio.read(tmp_path / "field.vtu")
    assert m.point_data["B_T"].shape == (len(m.points), 3) and np.all(np.isfinite(m.point_data["psi_Wb"]))


@pytest.mark.parametrize("argv, name", [(["--diameter-mm", "-10", "--height-mm", "4"], "--diameter-mm"),
                                        (["--diameter-mm", "10", "--height-mm", "4", "--gap-um", "-3"], "--gap-um"),
                                        (["--diameter-mm", "10", "--height-mm", "4", "--bead-mu-r", "0.5"],
                                         "--bead-mu-r")])
def test_force_command_bad_input(argv, name):
    args = _parse(["force"] + argv)
    args.out = None
    with pytest.raises(ValueError, match=name):
        args.func(args)


def test_modules_import_no_heavy_library():
    code = ("import sys, femgran.fem.magnetostatics, femgran.cli.force; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('gmsh', 'skfem', 'magpylib', 'matplotlib', 'meshio')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=dict(os.environ)).stdout
    assert out.strip() == "[]"
