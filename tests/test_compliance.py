"""Magnet compliance, effective substrate stiffness and tables."""

import math

import numpy as np
import pytest
from _support import FEM_RTOL, ROUNDOFF, SOLVED_ZERO

from femgran.lattice.contact import paper_setup
from femgran.fem.analytic import axial_compliance, timoshenko_tip_compliance
from femgran.fem.compliance import halfspace_patch_compliance, harmonic_compliance, interface_compliance
from femgran.fem.magnet import MagnetSpec, build_magnet
from femgran.fem.modes import solve_modes
from femgran.lattice import lower_gap_edge_Hz
from femgran.materials import NDFEB
from femgran.coupling.substrate import effective_setup, effective_substrate_stiffness, series_stiffness

pytestmark = pytest.mark.gmsh
D = 10e-3


@pytest.fixture(scope="module")
def tall():
    model, _ = build_magnet(MagnetSpec(height=42.94e-3), cache=False)
    return model


def rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_slender_static_compliance_matches_beam_theory():
    H = 6 * D
    model, _ = build_magnet(MagnetSpec(height=H), cache=False)
    ic = interface_compliance(model)
    d = ic.diagonal(ic.matrix)
    assert d["lateral_m_per_N"] == pytest.approx(timoshenko_tip_compliance(D, H, NDFEB), rel=0.02)
    assert d["axial_m_per_N"] == pytest.approx(axial_compliance(D, H, NDFEB), rel=0.01)
    # torsion of a circular shaft: theta / T = H / (G J), J = pi R^4 / 2
    J = math.pi * (D / 2) ** 4 / 2
    assert d["twist_rad_per_Nm"] == pytest.approx(H / (NDFEB.shear_modulus * J), rel=0.01)


def test_compliance_symmetric_and_diagonal(tall):
    ic = interface_compliance(tall)
    C = ic.matrix
    assert np.allclose(C, C.T, rtol=0, atol=SOLVED_ZERO * np.abs(C).max())
    assert ic.offdiagonal_rel() < 1e-4
    assert C[0, 0] == pytest.approx(C[2, 2], rel=1e-4)  # lateral x = lateral z


def test_mode_acceleration_against_direct_solves(tall):
    modes = solve_modes(tall, 20, classify=False)
    ic = interface_compliance(tall, modes)
    f1 = modes.frequencies[0]
    away = [10.0, 0.5 * f1, 2.5 * f1, 0.4 * ic.valid_below_Hz]
    near = [0.98 * f1, 1.02 * f1]
    Ch = harmonic_compliance(tall, away + near)
    Cd = ic.dynamic(away + near)
    for i in range(len(away)):
        assert rel(Cd[i], Ch[i]) < 1e-4
    for i in range(len(away), len(away) + len(near)):
        assert rel(Cd[i], Ch[i]) < 1e-3


def test_classified_modes_give_the_exact_dynamic_compliance(tall):
    """Rotating degenerate flexural pairs to x/z must not leak into C(f): the modal sum uses the
    exact pairs (Modes.unrotated); per direction, not only the x/z mean, against direct solves."""
    modes = solve_modes(tall, 20)
    assert modes.unrotated is not None and modes.kinds[0] == "flexural"
    f = [0.5 * modes.frequencies[3], 0.72 * modes.frequencies[3]]  # below the second flexural pair
    Ch = harmonic_compliance(tall, f)
    Cd = interface_compliance(tall, modes).dynamic(f)
    for i in range(len(f)):
        for j in range(4):
            assert abs(Cd[i, j, j] / Ch[i, j, j] - 1) < 1e-5


def test_mode_acceleration_error_falls_with_modes():
    model, _ = build_magnet(MagnetSpec(height=4e-3, mesh_size=1.2e-3), cache=False)
    f = [0.3 * 155.9e3]
    Ch = harmonic_compliance(model, f)
    errs = []
    for m in (5, 40):
        ic = interface_compliance(model, solve_modes(model, m, classify=False))
        errs.append(rel(ic.dynamic(f)[0], Ch[0]))
    assert errs[1] < 0.2 * errs[0] and errs[1] < 1e-6


def test_halfspace_patch_formula_limits():
    # nu = 0: Boussinesq and Cerruti mean displacements coincide
    C = halfspace_patch_compliance(1e-3, 80e9, 0.0)
    assert C[0, 0] == pytest.approx(C[1, 1], rel=1e-14)
    # against a numerical double average of the point-load kernels over the disc
    rng = np.random.default_rng(1)
    a, G, nu = 1.0, 1.0, 0.3
    n = 400_000
    r1, r2 = a * np.sqrt(rng.random((2, n)))
    t1, t2 = 2 * np.pi * rng.random((2, n))
    dx = r1 * np.cos(t1) - r2 * np.cos(t2)
    dy = r1 * np.sin(t1) - r2 * np.sin(t2)
    r = np.hypot(dx, dy)
    # mean over the disc of the displacement under a uniform load of unit resultant
    w = np.mean((1 - nu) / (2 * math.pi * G * r))  # Boussinesq kernel
    u = np.mean(((1 - nu) + nu * dx**2 / r**2) / (2 * math.pi * G * r))  # Cerruti kernel
    Cref = halfspace_patch_compliance(a, G, nu)
    assert w == pytest.approx(Cref[1, 1], rel=0.02) and u == pytest.approx(Cref[0, 0], rel=0.02)


def test_patch_circle_imprinted_and_integrated_exactly():
    """The patch's circle is in the mesh: averages over the disc are exact up to the curved edges.

    Measured (x^2 over a disc of 1.5 mm): imprinted 6.6e-5 (elements a/4), 4.6e-6 (a/8);
    sampled indicator on a mesh without the circle -4.0e-4 and -2.3e-3 (erratic).
    """
    from femgran.fem.compliance import patch_coupling
    from femgran.fem.elasticity import _scalar_node_of_mesh_node

    a = 1.5e-3
    model, _ = build_magnet(MagnetSpec(height=10e-3, patch_radius=a, refine_radius=1.25 * a, refine_size=a / 4),
                            cache=False)
    assert "patch" in model.mesh.facets
    pts = model.mesh.points
    on_disc = np.unique(model.mesh.facets["patch"].ravel())
    assert np.hypot(pts[on_disc, 0], pts[on_disc, 2]).max() == pytest.approx(a, rel=1e-9)
    node_of = _scalar_node_of_mesh_node(model)
    u = np.zeros(model.K.shape[0])
    u[3 * node_of + 0] = pts[:, 0] ** 2  # u_x = x^2, u_y = 1, u_z = x z: P2 holds them exactly
    u[3 * node_of + 1] = 1.0
    u[3 * node_of + 2] = pts[:, 0] * pts[:, 2]
    q = patch_coupling(model, a) @ u
    assert q[0] == pytest.approx(a**2 / 4, rel=1e-4)  # mean of x^2 over the disc
    assert q[1] == pytest.approx(1.0, rel=ROUNDOFF)
    assert abs(q[2]) < 1e-6 * a**2


@pytest.mark.slow
def test_patch_independent_of_patch_radius():
    # tall magnet, a_p = 2, 1, 0.5 mm: the circle imprinted, elements of a_p / 8 within 1.25 a_p,
    # growing at slope 0.3. Measured: lateral within 0.015 % over the factor 4; axial 2.6445,
    # 2.6315, 2.6240e-9 m/N: 0.78 % over the factor 4, the step shrinking as a_p does (0.50 %,
    # then 0.29 %). (Before the circle and the gentler grading: 1.2 %.)
    H = 42.94e-3
    out = []
    for ap in (2e-3, 1e-3, 0.5e-3):
        model, _ = build_magnet(MagnetSpec(height=H, refine_radius=1.25 * ap, refine_size=ap / 8, refine_growth=0.3,
                                           patch_radius=ap), cache=False)
        ic = interface_compliance(model, definition="patch", patch_radius=ap)
        out.append(ic.diagonal(ic.matrix))
    lat = np.array([o["lateral_m_per_N"] for o in out])
    ax = np.array([o["axial_m_per_N"] for o in out])
    assert np.ptp(lat) / lat[-1] < 1e-3
    assert np.ptp(ax) / ax[-1] < 0.01
    steps = np.abs(np.diff(ax))
    assert steps[1] < steps[0]  # it stops depending on a_p as a_p shrinks


def test_series_stiffness_limits():
    assert series_stiffness(1e7, 0.0) == pytest.approx(1e7)
    assert series_stiffness(0.0, 1e-7) == 0.0
    assert series_stiffness(1e7, 1e-7) == pytest.approx(1 / (1e-7 + 1e-7))
    assert series_stiffness(1e7, -2e-7) < 0  # above a resonance: reported, not clipped
    with pytest.raises(ValueError):
        series_stiffness(-1.0, 1e-7)


def test_effective_substrate_of_the_paper_magnets():
    """The paper's numbers through this path (D = 10 mm assumed): stated, not tuned."""
    s = paper_setup()
    res = {}
    for name, H in (("tall", 42.94e-3), ("short", 4e-3)):
        model, _ = build_magnet(MagnetSpec(height=H), cache=False)
        ic = interface_compliance(model)
        d = ic.diagonal(ic.matrix)
        eff = effective_substrate_stiffness(s.Kt_S, s.Kt_N, s.Kt_T, d["lateral_m_per_N"], d["axial_m_per_N"],
                                            d["twist_rad_per_Nm"])
        res[name] = (eff, lower_gap_edge_Hz(effective_setup(s, eff)))
    short_eff, short_edge = res["short"]
    assert short_eff.Kt_S_eff == pytest.approx(s.Kt_S, rel=0.05)  # 4 mm magnet: within a few percent
    tall_eff, tall_edge = res["tall"]
    assert tall_eff.Kt_S_eff < 0.3 * s.Kt_S  # the tall magnet's compliance dominates the contact's
    assert 1500 < tall_edge < 2300  # what it gives (about 1885 Hz), next to the measured 1870 Hz


def test_table_with_local_processes_and_dask(tmp_path):
    import distributed

    from femgran.coupling.tables import TABLE_COLUMNS, SweepSpec, substrate_table

    s = paper_setup()
    sweep = SweepSpec(diameters=(D,), heights=(4e-3, 8e-3), forces=(5.0, 10.0), shear_models=("hertz", "rough"),
                      frequencies=(0.0, 1000.0, 2000.0), setup=s, magnet=NDFEB,
                      magnet_fields={"mesh_size": 2.5e-3})
    rows, geoms = substrate_table(sweep, workers=1, progress=False)
    assert len(rows) == 2 * 2 * 2 * 3 and len(rows[0]) == len(TABLE_COLUMNS)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        rows_d, _ = substrate_table(sweep, scheduler=cluster.scheduler_address, progress=False)
    assert np.allclose(np.array([r[5:] for r in rows], float), np.array([r[5:] for r in rows_d], float),
                       rtol=FEM_RTOL)  # the same solves, scheduled two ways


def test_table_cli_bad_inputs(tmp_path, capsys):
    from femgran.cli import main

    out = tmp_path / "t"
    for argv in (["table", "--forces-N", "-1"], ["table", "--heights-mm"],
                 ["table", "--heights-mm", "4", "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout-s", "1"]):
        assert main(argv + ["--out", str(out)]) == 2
        assert not out.exists()
    capsys.readouterr()
