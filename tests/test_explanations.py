"""The hypothesis test's machinery against independent truth: planted parameters, limits, two routes, dense solves."""

import math

import numpy as np
import pytest
from _support import LATTICE_RTOL

from femgran.coupling import coupled_cell, dynamic_substrate, self_consistent_edge_Hz
from femgran.fem.reduction import ReducedMagnet
from femgran.lattice import bead_chain_cell, chain_stiffness, finite_chain_spectrum, paper_setup
from femgran.lattice.complex import cell_dofs
from femgran.lattice.features import ExtractorSettings
from femgran.study.explanations import (
    Context,
    MagnetModel,
    Variant,
    chain_first_resonance_Hz,
    fit_continuous,
    fit_on_grid,
    k0_edge_Hz,
    predict,
)
from femgran.study.observables import Observable

CTX = Context((100.0, 15000.0), 0.01, ExtractorSettings())
EDGE = Observable("edge", "gap_edge", value_Hz=1870.0, beads=(5,))
DIP = Observable("dip", "dip", value_Hz=4570.0, beads=(5, 15))
GAPS = Observable("gaps", "gap_count", count=3)


def _toy_magnet(f1_Hz=3400.0, f2_Hz=9000.0):
    """A reduced magnet without finite elements: two modes, one per plane, and a residual flexibility."""
    w = 2 * math.pi * np.array([f1_Hz, f2_Hz])
    gains = np.array([[0.8, 0.0, 0.0, 0.0], [0.0, 0.0, 0.7, 2.0]])
    resid = np.array([2e-8, 1e-9, 2e-8, 5e-4])
    static = resid + (gains**2 / w[:, None] ** 2).sum(axis=0)
    return ReducedMagnet(w, gains, ("sagittal", "horizontal"), resid, static)


def _rigid(lam_um=None, F=10.0):
    s = paper_setup(F=F) if lam_um is None else paper_setup(F=F, shear_model="rough", elastic_length=lam_um * 1e-6)
    return {"tall": MagnetModel("tall", bead_chain_cell(s), k0_edge_Hz(bead_chain_cell(paper_setup(F=F))))}


@pytest.mark.parametrize("drive_kind", ["force", "displacement"])
@pytest.mark.parametrize("n", [1, 2, 5, 15])
def test_block_tridiagonal_chain_solve_equals_the_dense_solve(n, drive_kind):
    """The chain solver (block elimination, magnet modal loss apart) against a dense solve assembled here."""
    cell = coupled_cell(paper_setup(), _toy_magnet(), loss_factor=3e-3)
    eta, f = 0.01, np.linspace(200.0, 14000.0, 37)
    sp = finite_chain_spectrum(cell, n, f, loss_factor=eta, drive_kind=drive_kind)
    dofs = cell_dofs(cell)
    d = dofs.size
    sel = np.ix_(dofs, dofs)
    K = chain_stiffness(cell, n, dofs) + np.kron(np.eye(n), cell.K0[sel])
    S = np.kron(np.eye(n), cell.structural[sel])
    M = np.diag(np.tile(cell.mass[dofs], n))
    p = int(np.flatnonzero(dofs == 0)[0])  # u_x of bead 1
    last = d * (n - 1) + p
    for i, fi in enumerate(f):
        w = 2 * math.pi * fi
        A = K * (1 + 1j * eta) + 1j * (3e-3 - eta) * S - w**2 * M
        if drive_kind == "force":
            b = np.zeros(d * n, complex)
            b[p] = 1.0
            u = np.linalg.solve(A, b)
        else:
            free = np.arange(d * n) != p
            u = np.zeros(d * n, complex)
            u[p] = 1.0
            u[free] = np.linalg.solve(A[np.ix_(free, free)], -A[free, p])
        assert sp.velocity["x"][i] == pytest.approx(abs(w * u[last]), rel=1e-9)


@pytest.mark.parametrize("n", [1, 2, 5, 15])
def test_transducer_bead_drive_equals_a_dense_chain_with_one_more_bead_held(n):
    """The transducer-bead drive (a bead glued to the transducer touching bead 1) against a dense solve of
    the n + 1 bead chain whose first bead's every DOF is prescribed (u_x = 1, the rest 0)."""
    cell = coupled_cell(paper_setup(), _toy_magnet(), loss_factor=3e-3)
    eta, f = 0.01, np.linspace(200.0, 14000.0, 37)
    sp = finite_chain_spectrum(cell, n, f, loss_factor=eta, drive_kind="transducer-bead")
    dofs = cell_dofs(cell)
    d = dofs.size
    sel = np.ix_(dofs, dofs)
    m = n + 1
    K = chain_stiffness(cell, m, dofs) + np.kron(np.eye(m), cell.K0[sel])
    S = np.kron(np.eye(m), cell.structural[sel])
    M = np.diag(np.tile(cell.mass[dofs], m))
    p = int(np.flatnonzero(dofs == 0)[0])
    held, free = np.arange(d), np.arange(d, d * m)
    u0 = np.zeros(d)
    u0[p] = 1.0
    last = d * (m - 1) + p
    for i, fi in enumerate(f):
        w = 2 * math.pi * fi
        A = K * (1 + 1j * eta) + 1j * (3e-3 - eta) * S - w**2 * M
        u = np.zeros(d * m, complex)
        u[:d] = u0
        u[free] = np.linalg.solve(A[np.ix_(free, free)], -A[np.ix_(free, held)] @ u0)
        assert sp.velocity["x"][i] == pytest.approx(abs(w * u[last]), rel=1e-8)


def test_transducer_bead_drive_is_refused_where_it_cannot_apply():
    with pytest.raises(ValueError, match="drive kind"):
        finite_chain_spectrum(paper_setup(), 3, [1000.0], drive_kind="glued")


def test_magnet_loss_bounds_the_response_at_its_resonance():
    """With the springs lossless, the magnet's modal loss alone sets the peak at its resonance."""
    f = np.linspace(3300.0, 3500.0, 801)
    peaks = []
    for eta_m in (1e-3, 1e-2):
        cell = coupled_cell(paper_setup(), _toy_magnet(), loss_factor=eta_m)
        v = finite_chain_spectrum(cell, 5, f, loss_factor=0.0, planes=["sagittal"]).velocity["x"]
        assert np.all(np.isfinite(v))
        peaks.append(v.max())
    assert peaks[0] > 3 * peaks[1]


def test_rigid_limit_of_the_coupled_cell_gives_the_rigid_predictions():
    """H1 with a magnet that has no modes and no flexibility is H0 (every observable, to 1e-9)."""
    rigid_magnet = ReducedMagnet(np.zeros(0), np.zeros((0, 4)), (), np.zeros(4), np.zeros(4))
    s = paper_setup()
    h0 = predict([EDGE, DIP, GAPS], _rigid(), "force", CTX)
    hertz = k0_edge_Hz(bead_chain_cell(s))
    h1 = predict([EDGE, DIP, GAPS], {"tall": MagnetModel("tall", coupled_cell(s, rigid_magnet, 1e-3), hertz)},
                 "force", CTX)
    for a, b in zip(h0, h1):
        assert a.name == b.name and a.consistent == b.consistent
        if isinstance(a.predicted, float):
            assert b.predicted == pytest.approx(a.predicted, rel=1e-9)
        else:
            assert a.predicted == b.predicted


@pytest.mark.parametrize("drive_kind", ["force", "displacement"])
def test_continuous_fit_recovers_a_planted_lambda(drive_kind):
    """Observables generated by H2 itself at lambda = 2.5 µm: the fit finds 2.5 µm and every observable holds."""
    truth = _rigid(2.5)
    edge = chain_first_resonance_Hz(truth["tall"].cell, 5, EDGE, drive_kind, CTX)
    planted = [Observable("edge", "gap_edge", value_Hz=edge, beads=(5,))]
    dip = predict([DIP], truth, drive_kind, CTX)[0].predicted
    planted.append(Observable("dip", "dip", value_Hz=dip, beads=(5,)))
    fit = fit_continuous(planted[0], lambda lam, only=None: _rigid(lam), planted, drive_kind, CTX,
                         (1e-3, 1e4), (1.0, 5.0), Variant(drive_kind))
    assert fit.parameter == pytest.approx(2.5, rel=1e-4)
    assert fit.in_range and fit.consistent
    assert all(abs(c.residual_rel) < 1e-4 for c in fit.checks)


def test_continuous_fit_says_when_no_value_reaches_the_edge():
    """An edge above Hertz's (the stiffest contact) cannot be reached by any rough-contact lambda."""
    fit = fit_continuous(Observable("edge", "gap_edge", value_Hz=9000.0, beads=(5,)),
                         lambda lam, only=None: _rigid(lam), [EDGE], "force", CTX, (1e-3, 1e-1), (1.0, 5.0),
                         Variant("force"))
    assert fit.parameter is None and not fit.consistent and "no value" in fit.note


def test_grid_fit_recovers_a_planted_parameter_between_grid_points():
    """A one-parameter family known only on a grid (as H1's D): the interpolated fit finds the planted value."""
    def models(x):  # K̃_S grows with the parameter, as the calibrated magnet's edge grows with D
        s = paper_setup().with_substrate(Kt_S=2e4 * x**2)
        return {"tall": MagnetModel("tall", bead_chain_cell(s), 3882.0)}

    x_true = 11.3
    edge = chain_first_resonance_Hz(models(x_true)["tall"].cell, 5, EDGE, "force", CTX)
    obs = [Observable("edge", "gap_edge", value_Hz=edge, beads=(5,))]
    grid = np.arange(6.0, 16.1, 2.0)
    at = [predict(obs, models(x), "force", CTX) for x in grid]
    fit = fit_on_grid(obs[0], grid, at, (6.0, 16.0), Variant("force"))
    assert fit.parameter == pytest.approx(x_true, rel=2e-3)
    assert any(lo <= x_true <= hi for lo, hi in fit.consistent_over)
    assert fit.consistent


@pytest.fixture(scope="module")
def tall():
    from femgran.fem.magnet import MagnetSpec
    from femgran.fem.solution import solve_magnet

    return solve_magnet(MagnetSpec(), 37.5e3, min_modes=4, reduce=True)


def test_dynamic_edge_two_routes_agree(tall):
    """Coupled cell (route 1) against the self-consistent k = 0 edge with the full dynamic C(f) (route 2)."""
    s = paper_setup()
    e1 = k0_edge_Hz(coupled_cell(s, tall.reduced))
    e2 = self_consistent_edge_Hz(s, dynamic_substrate(s, tall.compliance), 3000.0)
    assert e1 == pytest.approx(e2, rel=1e-4)
    # and the dynamic edge lies well below the static-compliance one (the magnet is amplified near f_flex1/2)
    from femgran.coupling import chain_on_magnet
    from femgran.lattice import ContactStiffness

    static = k0_edge_Hz(bead_chain_cell(chain_on_magnet(s, ContactStiffness(s.Kt_N, s.Kt_S, s.Kt_T),
                                                         tall.compliance)[1]))
    assert e1 < 0.93 * static


def test_calibrated_solve_hits_its_target():
    """solve_calibrated: the returned magnet's f_flex1 is the target to its rtol, and re-solving it agrees."""
    from femgran.fem.magnet import MagnetSpec
    from femgran.fem.solution import solve_calibrated, solve_magnet

    spec = MagnetSpec(diameter=8e-3, height=38e-3, mesh_size=2.5e-3)
    sol = solve_calibrated(spec, 3400.0, rtol=2e-4, min_modes=4, reduce=False)
    assert sol.f_flex1_Hz == pytest.approx(3400.0, rel=2e-4)
    again = solve_magnet(spec.with_height(sol.spec.height), min_modes=4, reduce=False)
    assert again.f_flex1_Hz == pytest.approx(sol.f_flex1_Hz, rel=1e-9)


def test_scene_conventions_are_the_fem_variants():
    from femgran.study.conventions import VARIANTS
    from femgran.study.observables import CONVENTIONS

    assert tuple(VARIANTS) == CONVENTIONS


def test_convention_solution_record_round_trip():
    """A convention job's cache record gives back the same convention and magnets (numbers only, no pickle)."""
    from femgran.study.conventions import ConventionSolution, PaperConvention
    from femgran.fem.magnet import MagnetSpec
    from femgran.fem.solution import solve_magnet

    sol = solve_magnet(MagnetSpec(diameter=8e-3, height=30e-3, mesh_size=3e-3), 20e3, min_modes=4, reduce=True)
    conv = PaperConvention("bead-mass", 8e-3, 30e-3, 22.7e3, 3400.0, True, "found", 3, 1.0)
    back = ConventionSolution.from_record(*ConventionSolution(conv, sol, sol).to_record())
    assert back.convention == conv
    assert back.tall.f_flex1_Hz == sol.f_flex1_Hz
    assert np.array_equal(back.short.reduced.gains, sol.reduced.gains)
    none = ConventionSolution.from_record(*ConventionSolution(PaperConvention("clamped", None, None, 1.0, None,
                                                                             False, "none")).to_record())
    assert none.tall is None and not none.convention.found


def test_measured_spectrum_made_by_the_model_is_met_and_fits_its_lambda(tmp_path):
    """A "measured" spectrum generated by H2 at lambda = 2.5 µm, read from a CSV by the scene reader: the
    model that made it meets it, the fit target is its first resonance and the fit finds 2.5 µm."""
    from femgran.study.competing import fit_target
    from femgran.study.scene import parse_scene

    f = np.linspace(100.0, 15000.0, 1500)
    v = finite_chain_spectrum(_rigid(2.5)["tall"].cell, 5, f, planes=["sagittal"]).velocity["x"]
    csv = tmp_path / "measured.csv"
    csv.write_text("f_Hz,amplitude\n" + "\n".join(f"{a:.17g},{b:.17g}" for a, b in zip(f, v)))
    scene = tmp_path / "s.toml"
    scene.write_text("""[study]
compute = ["dispersion"]
[beads]
diameter_mm = 15.875
[contacts]
F0_N = 4.0
F_N = 10.0
[[observed]]
name = "mine"
kind = "spectrum"
file = "measured.csv"
beads = [5]
""")
    from femgran.study.scene import load_scene

    obs = load_scene(scene).observed
    assert obs[0].kind == "spectrum" and len(obs[0].spectrum[0]) == 1500
    checks = predict(obs, _rigid(2.5), "force", CTX)
    assert [c.name for c in checks] == ["mine:edge", "mine:gaps"]
    assert all(c.consistent for c in checks) and abs(checks[0].residual_rel) < LATTICE_RTOL
    assert not predict(obs, _rigid(1.0), "force", CTX)[0].consistent  # a stiffer contact moves the edge
    target = fit_target(obs, CTX)
    fit = fit_continuous(target, lambda lam, only=None: _rigid(lam), obs, "force", CTX, (1e-3, 1e4), (1.0, 5.0),
                         Variant("force"))
    assert fit.parameter == pytest.approx(2.5, rel=1e-3) and fit.consistent
    bad = scene.read_text().replace("measured.csv", "missing.csv")
    with pytest.raises(ValueError, match="no such file missing.csv"):  # names the file it looked for
        parse_scene(bad, source=str(scene))


def test_damped_dynamic_compliance_route_2_equals_the_damped_coupled_cell(tall):
    """The magnet's modal loss in C(f) (route 2) and in the coupled cell (route 1): the same spectrum."""
    s = paper_setup()
    f = np.linspace(500.0, 9000.0, 120)
    eta_m = 0.01
    r1 = finite_chain_spectrum(coupled_cell(s, tall.reduced, eta_m), 5, f, loss_factor=0.0,
                               planes=["sagittal"]).velocity["x"]
    r2 = finite_chain_spectrum(s, 5, f, loss_factor=0.0, planes=["sagittal"],
                               substrate=dynamic_substrate(s, tall.compliance, loss_factor=eta_m)).velocity["x"]
    assert np.all(np.isfinite(r2))
    d = np.abs(r2 / r1 - 1)
    # off the resonances to 1e-4; on the sharpest peaks (damped by the magnet alone) the reduction's
    # residual flexibility shifts the peak a little and the levels there differ more
    assert np.median(d) < 2e-4 and np.quantile(d, 0.9) < 2e-3
    # no loss: the damped formula's limit is the undamped mode acceleration
    C0 = tall.compliance.dynamic(f)
    assert np.allclose(tall.compliance.dynamic(f, 1e-12), C0, rtol=1e-8, atol=0)


def test_each_single_unknown_hypothesis_runs_alone():
    """The model factory and one function per hypothesis: H0 and H2 on the paper's scene without FEM magnets."""
    from femgran.study.competing import ExplanationModels, _context, fit_target, h0_hertz_rigid, h2_rough_rigid
    from femgran.study.plan import Solutions
    from femgran.study.scene import default_scene_path, load_scene

    scene = load_scene(default_scene_path())
    models = ExplanationModels(scene, [], Solutions(()))
    assert not models.have_fem and models.sweep == {}
    ctx = _context(scene)
    obs = scene.observed
    h0 = h0_hertz_rigid(models, obs, ctx)
    assert h0.name == "H0" and not h0.consistent
    edge = next(c for c in h0.fits[0].checks if c.name == "lower-edge")
    assert edge.predicted > 1.5 * 1870  # Hertz on rigid magnets: far above the measured edge
    h2 = h2_rough_rigid(models, obs, fit_target(obs, ctx), ctx)
    force_fit = next(f for f in h2.fits if f.variant.drive_kind == "force")
    assert force_fit.parameter == pytest.approx(3.578, rel=2e-3)  # F / K̃_S of the 5-bead edge at F = 10 N
