"""The mesh path on public benchmarks, against closed forms computed here (never recorded outputs).

* thick plate 10 x 10 x 1 m, hard simple support, through ``femgran modes --mesh ... --fix ... --json``:
  the exact 3D frequencies are the antisymmetric Rayleigh-Lamb roots at kappa = pi sqrt(p^2+q^2)/a
  and omega = c_T kappa (root finding on the frequency function, checked against its thin-plate limit);
* the free sphere (Lamb 1882): spheroidal and torsional roots, checked against tabulated values;
* per-component supports, mesh reading (first and second order), the residual check's scale.
"""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest
import scipy.sparse as sp

from femgran.cli import main
from femgran.fem import assemble_elasticity, read_mesh
from femgran.fem.analytic import (NAFEMS_FV12_HZ, axial_compliance, free_plate_kirchhoff_frequencies,
                                  rayleigh_lamb_antisymmetric, simply_supported_plate_frequencies, sphere_frequencies,
                                  timoshenko_tip_compliance)
from femgran.fem.modes import backward_errors, solve_modes
from femgran.materials import Material

from _support import LATTICE_RTOL, RESIDUAL_MAX, ROUNDOFF, SOLVED_ZERO
from _support import public_meshes as pm

pytestmark = pytest.mark.gmsh
STEEL = Material(E=200e9, nu=0.3, rho=8000.0, name="steel")
MAT = ["--E-GPa", "200", "--nu", "0.3", "--rho-kg-m3", "8000"]
FIXES = sum([["--fix", f] for f in pm.SIMPLE_SUPPORT], [])


def _modes_json(argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["modes", *argv, "--json"])
    assert code == 0
    return json.loads(buf.getvalue())


# ----------------------------------------------------------------------------- the closed forms themselves


def test_rayleigh_lamb_thin_limit_and_shear_modes():
    """The lowest antisymmetric root tends to Kirchhoff's omega = kappa^2 sqrt(D / rho t) for a thin plate."""
    t, a = 0.01, 10.0
    D = STEEL.E * t**3 / (12 * (1 - STEEL.nu**2))
    kirchhoff = 2 * math.pi**2 / a**2 * math.sqrt(D / (STEEL.rho * t)) / (2 * math.pi)
    f = simply_supported_plate_frequencies(a, t, STEEL, n=1)[0]
    assert f[1] == "flexural" and f[0] == pytest.approx(kirchhoff, rel=2e-4) and f[0] < kirchhoff
    exact = simply_supported_plate_frequencies(10.0, 1.0, STEEL, n=9)
    shear = [r for r in exact if r[1] == "shear"]
    assert [r[2] for r in shear] == [(0, 1), (1, 0), (1, 1)]
    cT = STEEL.shear_wave_speed
    assert shear[0][0] == pytest.approx(cT / 20.0, rel=1e-14)
    for f_Hz, kind, (p, q) in exact:  # each flexural value is a root of the frequency function
        if kind == "flexural":
            kap = math.pi * math.hypot(p, q) / 10.0
            w = 2 * math.pi * f_Hz
            lo, hi = rayleigh_lamb_antisymmetric(np.array([0.999 * w, 1.001 * w]), kap, 1.0, STEEL)
            assert lo * hi < 0


def test_lamb_sphere_tabulated_roots():
    """nu = 1/4: omega R / c_T = 2.501 (T2), 2.640 (S2), 3.425 (S1), 3.865 (T3), 4.440 (S0)."""
    m = Material(E=1.0, nu=0.25, rho=1.0)
    eta = {}
    for f, k, n, _ in sphere_frequencies(1.0, m, 0.75):  # ascending: keep each family's first root
        eta.setdefault((k, n), f * 2 * math.pi / m.shear_wave_speed)
    assert eta[("torsional", 2)] == pytest.approx(2.5011, abs=2e-4)
    assert eta[("spheroidal", 2)] == pytest.approx(2.6399, abs=2e-4)
    assert eta[("spheroidal", 1)] == pytest.approx(3.4245, abs=2e-4)
    assert eta[("torsional", 3)] == pytest.approx(3.8647, abs=2e-4)
    assert eta[("spheroidal", 0)] == pytest.approx(4.4399, abs=2e-4)


# ----------------------------------------------------------------------------- the thick plate through the CLI


def _plate_errors(tmp_path, h, layers):
    path = pm.plate(tmp_path / "plate.msh", 10, 10, 1, h, layers=layers)
    r = _modes_json(["--mesh", str(path), *FIXES, *MAT, "--n", "9"])
    exact = simply_supported_plate_frequencies(10.0, 1.0, STEEL, n=9)
    f = np.array([m["f_Hz"] for m in r["modes"]])
    err = f / np.array([e[0] for e in exact]) - 1
    kinds = [m["kind"] for m in r["modes"]]
    want = ["out-of-plane" if e[1] == "flexural" else "in-plane" for e in exact]
    return r, err, kinds, want


def test_thick_plate_first_nine_modes_cli(tmp_path):
    """16k DOF in a few seconds: 0.4 % (P2 converges from above; the in-plane shear modes to 1e-5)."""
    r, err, kinds, want = _plate_errors(tmp_path, 0.7, 2)
    assert r["classification"] == "plate" and r["axis"] == "z"
    assert kinds == want
    assert np.all(err > -1e-6) and np.abs(err).max() < 4e-3
    assert max(m["residual"] for m in r["modes"]) < RESIDUAL_MAX


@pytest.mark.slow
def test_thick_plate_first_nine_modes_cli_to_0p1_percent(tmp_path):
    """The issue's 0.1 % over the first nine modes: h 0.6 m, 4 layers, 36.6k DOF, ~6 s, measured 8.4e-4
    (F(1,3)/(3,1) the worst; the cheapest level measured that meets it with a margin: h 0.65 / 4 layers
    gives 1.0e-3, h 0.7 / 5 layers 1.0e-3, h 0.6 / 3 layers 1.2e-3; docs/validation.md, Benchmarks)."""
    r, err, kinds, want = _plate_errors(tmp_path, 0.6, 4)
    assert r["ndof"] < 40_000
    assert kinds == want
    assert np.all(err > -1e-6) and np.abs(err).max() < 1e-3
    assert max(m["residual"] for m in r["modes"]) < RESIDUAL_MAX


# ----------------------------------------------------------------------------- the free sphere


def test_free_sphere_multiplets(tmp_path):
    """Six rigid modes marked; T2, S2, S1, T3, S3 labelled and within 1 % on a coarse curved P2 mesh
    (3.7k DOF, measured 0.62 %; benchmarks/bench_public.py: 0.09 % at 13k DOF)."""
    path = pm.sphere(tmp_path / "ball.msh", 1.0, 0.5)
    exact = sphere_frequencies(1.0, STEEL, 2000.0)[:5]
    n = 6 + sum(e[3] for e in exact)
    r = _modes_json(["--mesh", str(path), *MAT, "--n", str(n)])
    kinds = [m["kind"] for m in r["modes"]]
    f = np.array([m["f_Hz"] for m in r["modes"]])
    assert kinds[:6] == ["rigid"] * 6 and r["classification"] == "sphere"
    i = 6
    for fe, kind, deg, mult in exact:
        assert kinds[i:i + mult] == [kind] * mult
        assert np.abs(f[i:i + mult] / fe - 1).max() < 1e-2, (kind, deg)
        i += mult


@pytest.mark.slow
def test_free_sphere_multiplets_to_0p05_percent(tmp_path):
    """The issue's 0.05 % on the first five elastic multiplets: curved P2 at h 0.17 m, 21.4k DOF, ~7 s,
    measured (worst member of each) T2 8.1e-5, S2 5.1e-5, S1 1.7e-4, T3 3.4e-4, S3 4.2e-4.
    The cheapest level measured that meets it with a margin (h 0.175: 4.8e-4, h 0.18: 5.8e-4)."""
    path = pm.sphere(tmp_path / "ball.msh", 1.0, 0.17)
    exact = sphere_frequencies(1.0, STEEL, 2000.0)[:5]
    n = 6 + sum(e[3] for e in exact)
    r = _modes_json(["--mesh", str(path), *MAT, "--n", str(n)])
    assert r["ndof"] < 25_000
    kinds = [m["kind"] for m in r["modes"]]
    f = np.array([m["f_Hz"] for m in r["modes"]])
    assert kinds[:6] == ["rigid"] * 6 and r["classification"] == "sphere"
    i = 6
    for fe, kind, deg, mult in exact:
        err = f[i:i + mult] / fe - 1
        assert kinds[i:i + mult] == [kind] * mult
        assert np.all(err > -1e-6) and np.abs(err).max() < 5e-4, (kind, deg, err)
        i += mult
    # measured: rigid ~4e-17, the multiplets' worst 1e-10..7e-10 over repeated runs (ARPACK's random start
    # vector; degenerate clusters): bounded at the solver's own acceptance, BACKWARD_ERROR_MAX = 1e-8
    assert max(m["residual"] for m in r["modes"]) < 1e-8


# ----------------------------------------------------------------------------- the free thin plate (NAFEMS FV12)


def test_free_plate_kirchhoff_ritz_and_the_nafems_values():
    """The Legendre Ritz is converged (12 and 24 terms agree to 2e-6), its square plate has the D4 pairs,
    its first three FV12 values are NAFEMS's to 2.2e-4, and NAFEMS's 4.233 / 7.416 Hz are 1.0 / 0.8 % above it."""
    f = free_plate_kirchhoff_frequencies(10, 10, 0.05, STEEL, n=9, terms=24)
    assert np.allclose(free_plate_kirchhoff_frequencies(10, 10, 0.05, STEEL, n=9, terms=12), f, rtol=2e-6)
    # the D4 pairs are exact in exact arithmetic (a symmetry, at any truncation); the dense Ritz solve
    # splits them by its round-off (~1e-9 measured, machine-dependent): zero to an absolute bound
    assert abs(f[4] - f[3]) <= LATTICE_RTOL * f[4] and abs(f[6] - f[5]) <= LATTICE_RTOL * f[6]
    D = STEEL.E * 0.05**3 / (12 * (1 - STEEL.nu**2))
    lam = 2 * math.pi * f * 100 * math.sqrt(STEEL.rho * 0.05 / D)
    assert lam[:7] == pytest.approx([13.468, 19.596, 24.270, 34.801, 34.801, 61.093, 61.093], abs=2e-3)
    ref = np.array(NAFEMS_FV12_HZ)
    assert np.abs(ref[:3] / f[:3] - 1).max() < 2.5e-4
    assert ref[3] / f[3] - 1 == pytest.approx(0.0102, abs=5e-4)
    assert ref[5] / f[5] - 1 == pytest.approx(0.0082, abs=5e-4)
    # a rectangle is not a square: no pairs, and the Ritz still holds its three rigid modes at zero
    g = free_plate_kirchhoff_frequencies(10, 5, 0.05, STEEL, n=4)
    assert np.all(np.diff(g) > 1e-3 * g[0])


@pytest.mark.slow
def test_fv12_free_thin_plate_to_0p2_percent(tmp_path):
    """NAFEMS FV12 through the CLI: one layer of P2 tets at h 0.3 m (50.5k DOF, ~6 s), six rigid modes,
    modes 7-12 within 0.2 % of the converged thin-plate values (measured worst 1.4e-3, mode 12) and
    modes 7-9 within 0.2 % of NAFEMS's. Modes 10-12 are 0.7-1.0 % below NAFEMS's 4.233 / 7.416 Hz,
    which are not the thin-plate eigenvalues (docs/validation.md, Benchmarks): checked, not hidden."""
    path = pm.plate(tmp_path / "fv12.msh", 10, 10, 0.05, 0.3, layers=1)
    r = _modes_json(["--mesh", str(path), *MAT, "--n", "13"])
    assert r["ndof"] < 55_000
    kinds = [m["kind"] for m in r["modes"]]
    assert kinds[:6] == ["rigid"] * 6 and kinds[6:] == ["out-of-plane"] * 7
    f = np.array([m["f_Hz"] for m in r["modes"]])[6:12]
    kir = free_plate_kirchhoff_frequencies(10, 10, 0.05, STEEL, n=6)
    assert np.abs(f / kir - 1).max() < 2e-3
    naf = np.array(NAFEMS_FV12_HZ)
    assert np.abs(f[:3] / naf[:3] - 1).max() < 2e-3
    assert np.all(f[3:] / naf[3:] - 1 < -5e-3)
    assert max(m["residual"] for m in r["modes"]) < RESIDUAL_MAX


# ----------------------------------------------------------------------------- compliance --mesh --interface


def test_compliance_mesh_interface_clamped_rod(tmp_path):
    """``femgran compliance --mesh --interface top --fix base:xyz`` on a gmsh rod (D 10 mm, H 100 mm, in mm).

    Twist: a tangential traction proportional to r on a clamped circular shaft is Saint-Venant's exact 3D
    solution (no warping, so the clamp is exact too) and the face's least-squares rotation is its theta:
    H / (G J) exactly (measured 5e-5). Lateral: Timoshenko H^3/(3EI) + H/(kappa G A) (Cowper's kappa),
    measured 0.993 of it, axial H/(EA) 0.997: the 3D clamp's restraint, O(D/H) (at H/D = 6: 0.989, 0.995).
    16k DOF, under 1 s."""
    D, H = 10e-3, 100e-3
    path = pm.cylinder(tmp_path / "rod.msh", 10.0, 100.0, 2.5)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["compliance", "--mesh", str(path), "--mesh-units", "mm", "--interface", "top",
                     "--fix", "base:xyz", *MAT, "--json"])
    assert code == 0
    r = json.loads(buf.getvalue())
    J = math.pi * (D / 2) ** 4 / 2
    assert r["twist_rad_per_Nm"] == pytest.approx(H / (STEEL.shear_modulus * J), rel=3e-4)
    assert r["lateral_m_per_N"] == pytest.approx(timoshenko_tip_compliance(D, H, STEEL), rel=1.5e-2)
    assert r["lateral_m_per_N"] < timoshenko_tip_compliance(D, H, STEEL)  # the clamp stiffens
    assert r["axial_m_per_N"] == pytest.approx(axial_compliance(D, H, STEEL), rel=5e-3)
    C = np.array(r["matrix"])
    assert np.allclose(C, C.T, rtol=0, atol=SOLVED_ZERO * np.abs(C).max()) and r["offdiagonal_rel"] < 1e-3
    assert C[0, 0] == pytest.approx(C[2, 2], rel=1e-3)  # the two lateral directions of a round rod


@pytest.mark.parametrize("extra, message", [
    (["--interface", "nowhere", "--fix", "base:xyz"], "no surface group 'nowhere'"),
    (["--interface", "side", "--fix", "base:xyz"], "not a flat face"),
    (["--interface", "top"], "needs a supported body"),
    (["--fix", "base:xyz"], "needs --interface"),
])
def test_compliance_mesh_errors_exit_2(tmp_path, capsys, extra, message):
    path = pm.cylinder(tmp_path / "rod.msh", 10.0, 60.0, 6.0, order=1)
    assert main(["compliance", "--mesh", str(path), "--mesh-units", "mm", *extra, "--json"]) == 2
    assert message in capsys.readouterr().err


# ----------------------------------------------------------------------------- supports and their errors


def test_fix_components_python(tmp_path):
    """fix={"x0": "yz"} holds exactly u_y, u_z on that face; clamp = fix "xyz"."""
    mesh = read_mesh(pm.plate(tmp_path / "p.msh", 10, 10, 1, 5.0, layers=1, order=1))
    model = assemble_elasticity(mesh, STEEL, clamp=(), fix={"x0": "yz"})
    assert model.supports == {"x0": "yz"}
    comps = np.unique(model.fixed % 3)
    assert comps.tolist() == [1, 2]
    nodes = np.unique(model.fixed // 3)
    assert np.allclose(model.node_coordinates[nodes, 0], 0.0)
    clamped = assemble_elasticity(mesh, STEEL, clamp=("x0",))
    both = assemble_elasticity(mesh, STEEL, clamp=(), fix={"x0": "xyz"})
    assert np.array_equal(clamped.fixed, both.fixed) and clamped.fixed.size == 3 * nodes.size


@pytest.mark.parametrize("fix, message", [
    ("nowhere:xy", "no surface group 'nowhere'"),
    ("x0:xw", "subset of 'xyz'"),
    ("x0:", "subset of 'xyz'"),
    ("x0:xx", "subset of 'xyz'"),
    ("x0", "GROUP:COMPONENTS"),
])
def test_fix_errors_exit_2(tmp_path, capsys, fix, message):
    path = pm.plate(tmp_path / "p.msh", 10, 10, 1, 5.0, layers=1, order=1)
    assert main(["modes", "--mesh", str(path), "--fix", fix, "--json"]) == 2
    assert message in capsys.readouterr().err
    with pytest.raises(ValueError, match="subset|no surface group|GROUP"):
        if ":" in fix:
            group, comps = fix.split(":")
            assemble_elasticity(read_mesh(path), STEEL, clamp=(), fix={group: comps})
        else:
            from femgran.fem.elasticity import parse_fix
            parse_fix(fix)


def test_fix_needs_mesh(capsys):
    assert main(["modes", "--fix", "base:xyz", "--json"]) == 2
    assert "--fix needs --mesh" in capsys.readouterr().err


# ----------------------------------------------------------------------------- reading meshes


@pytest.mark.parametrize("order", [1, 2])
def test_read_plain_gmsh_msh(tmp_path, order):
    """A plain .msh (no sidecar) with named groups; second order keeps the curved surface."""
    path = pm.sphere(tmp_path / "ball.msh", 1.0, 0.5, order=order)
    mesh = read_mesh(path)
    assert mesh.order == order and set(mesh.volumes) == {"ball"} and set(mesh.facets) == {"surface"}
    assert mesh.facets["surface"].shape[1] == (6 if order == 2 else 3)
    r = np.linalg.norm(mesh.points[np.unique(mesh.facets["surface"])], axis=1)
    assert np.allclose(r, 1.0, atol=1e-6)  # every surface node, mid-edge ones too, on the sphere
    exact = 4 / 3 * math.pi
    assert abs(mesh.volume() / exact - 1) < (5e-4 if order == 2 else 8e-2)  # measured 1.5e-4 / 3.5e-2
    # the geometry the assembly integrates on is curved between the nodes, not only at them:
    # radius at the surface quadrature points of the (isoparametric) scikit-fem mesh
    from skfem import ElementTetP1, ElementTetP2, FacetBasis

    from femgran.fem.geometry import to_skfem
    fb = FacetBasis(to_skfem(mesh), ElementTetP2() if order == 2 else ElementTetP1(), intorder=6)
    dr = np.abs(np.linalg.norm(np.asarray(fb.global_coordinates()), axis=0) - 1).max()
    assert (dr < 1e-3) if order == 2 else (dr > 1e-2)  # measured 2.2e-4 (P2, curved) / 2.8e-2 (flat)
    mm = read_mesh(path, units="mm")
    assert np.allclose(mm.points, 1e-3 * mesh.points)
    with pytest.raises(ValueError, match="units"):
        read_mesh(path, units="inch")


def test_read_meshio_file_and_bad_file(tmp_path):
    import meshio

    src = pm.sphere(tmp_path / "ball.msh", 1.0, 0.6, order=2)
    meshio.write(tmp_path / "ball.vtu", meshio.read(src))
    mesh = read_mesh(tmp_path / "ball.vtu")
    assert mesh.order == 2 and len(mesh.volumes) == 1 and len(mesh.facets) == 1
    assert mesh.volume() == pytest.approx(read_mesh(src).volume(), rel=ROUNDOFF)
    (tmp_path / "junk.msh").write_text("not a mesh")
    with pytest.raises(ValueError, match="is not a gmsh mesh file"):
        read_mesh(tmp_path / "junk.msh")
    with pytest.raises(ValueError, match="no such file"):
        read_mesh(tmp_path / "missing.msh")


# ----------------------------------------------------------------------------- the residual check's scale


def test_backward_error_is_scale_free():
    """Scaling K and M by 1e12 / 1e-9 (units) leaves the backward error alone; a rigid mode scores ~eps."""
    rng = np.random.default_rng(1)
    n = 60
    A = rng.standard_normal((n, n))
    K = sp.csr_matrix(A @ A.T)
    K = K - sp.diags(np.asarray(K.sum(axis=1)).ravel() * 0)  # dense SPD
    M = sp.identity(n, format="csr")
    lam, X = np.linalg.eigh(K.toarray())
    e1 = backward_errors(K, M, X[:, :4], lam[:4])
    e2 = backward_errors(1e12 * K, 1e-9 * M, X[:, :4], 1e21 * lam[:4])
    assert np.all(e1 < ROUNDOFF) and np.allclose(e1, e2, rtol=1e-6, atol=1e-17)  # n eps = 1.3e-14 for n = 60


def test_badly_scaled_free_thin_plate_passes_the_check(tmp_path):
    """NAFEMS FV12's plate (lambda_1 ~ 2e-11 ||K||/||M||) on a coarse mesh: six rigid modes, no false failure."""
    path = pm.plate(tmp_path / "fv12.msh", 10, 10, 0.05, 1.5, layers=2)
    model = assemble_elasticity(read_mesh(path), STEEL, clamp=())
    modes = solve_modes(model, 8, classify="auto")
    assert modes.kinds[:6] == ("rigid",) * 6 and modes.kinds[6] == "out-of-plane"
    assert modes.residuals.max() < RESIDUAL_MAX
    assert 1.5 < modes.frequencies[6] < 1.9  # NAFEMS 1.622 Hz, a coarse mesh is stiff
