"""Magnet FEM: assembly against scikit-fem, closed forms, Timoshenko, convergence, stability, I/O."""

import math
import os

import numpy as np
import pytest
from _support import RESIDUAL_MAX, ROUNDOFF

from femgran.fem import CylinderSpec, assemble_elasticity, build_cylinder_mesh, load_mesh, mesh_cylinder, save_mesh
from femgran.fem.analytic import (
    timoshenko_cantilever_frequencies,
    timoshenko_tip_compliance,
    torsional_frequencies,
)
from femgran.fem.magnet import MagnetSpec, magnet_modes
from femgran.fem.modes import solve_modes
from femgran.materials import NDFEB, Material

pytestmark = pytest.mark.gmsh
D = 10e-3


def torsion_error(H, **kw):
    _, modes, _ = magnet_modes(MagnetSpec(diameter=D, height=H, **kw), 8)
    f = modes.frequencies[modes.first("torsional")]
    return f / torsional_frequencies(H, kw.get("material", NDFEB), 1)[0] - 1


# ----------------------------------------------------------------- assembly


@pytest.mark.parametrize("order, mesh_order", [(1, 1), (2, 1), (2, 2)])
def test_assembly_equals_scikit_fem_forms(order, mesh_order):
    from skfem import Basis, BilinearForm, ElementTetP1, ElementTetP2, ElementVector, asm
    from skfem.helpers import dot
    from skfem.models.elasticity import lame_parameters, linear_elasticity

    from femgran.fem.elasticity import QUADRATURE_ORDER, to_skfem

    mesh = build_cylinder_mesh(CylinderSpec(D, 12e-3, mesh_size=4e-3, order=mesh_order))
    model = assemble_elasticity(mesh, NDFEB, element_order=order)
    skm = to_skfem(mesh, order)
    e = ElementVector(ElementTetP2() if order == 2 else ElementTetP1())
    qk, qm = QUADRATURE_ORDER[(order, mesh_order if order == 2 else 1)]
    K = asm(linear_elasticity(*lame_parameters(NDFEB.E, NDFEB.nu)), Basis(skm, e, intorder=qk))
    M = asm(BilinearForm(lambda u, v, w: NDFEB.rho * dot(u, v)), Basis(skm, e, intorder=qm))
    assert abs(K - model.K).max() <= ROUNDOFF * abs(K).max()
    assert abs(M - model.M).max() <= ROUNDOFF * abs(M).max()


def test_mass_matrix_gives_mass_and_rigid_translations_are_free():
    mesh = build_cylinder_mesh(CylinderSpec(D, 20e-3, mesh_size=4e-3))
    model = assemble_elasticity(mesh, NDFEB, clamp=())
    ex = np.zeros(model.K.shape[0])
    ex[0::3] = 1.0
    assert ex @ model.M @ ex == pytest.approx(NDFEB.rho * mesh.volume(), rel=1e-12)
    assert np.abs(model.K @ ex).max() <= 1e-9 * abs(model.K).max()


def test_curved_mesh_volume_is_the_cylinders():
    H = 20e-3
    curved = build_cylinder_mesh(CylinderSpec(D, H, mesh_size=3e-3, order=2)).volume()
    straight = build_cylinder_mesh(CylinderSpec(D, H, mesh_size=3e-3, order=1)).volume()
    exact = math.pi * (D / 2) ** 2 * H
    assert abs(curved / exact - 1) < 2e-4 < abs(straight / exact - 1)


def test_groups_and_glue_layer_are_conformal():
    mesh = build_cylinder_mesh(CylinderSpec(D, 8e-3, mesh_size=3e-3, glue_thickness=0.5e-3))
    assert set(mesh.volumes) == {"magnet", "glue"}
    assert {"base", "top", "side", "interface"} <= set(mesh.facets)
    assert np.allclose(mesh.points[mesh.facets["base"].ravel(), 1], -0.5e-3)
    assert np.allclose(mesh.points[mesh.facets["interface"].ravel(), 1], 0.0)
    top = mesh.points[mesh.facets["top"].ravel()]
    assert np.allclose(top[:, 1], 8e-3) and np.any(np.all(np.isclose(top, [0, 8e-3, 0], atol=1e-12), axis=1))


# ----------------------------------------------------------------- closed forms


@pytest.mark.parametrize("HD", [1.0, 4.294, 20.0])
def test_torsion_exact_at_default_settings(HD):
    assert abs(torsion_error(HD * D)) < 1e-4


@pytest.mark.parametrize("HD", [0.4, 0.5])
def test_torsion_within_the_disc_rules_target(HD):
    # discs (H/D < 0.7) are meshed for 1e-3 (H/4 in-plane), not the tall rule's 1e-4
    assert abs(torsion_error(HD * D)) < 1e-3


@pytest.mark.slow
def test_torsion_exact_thin_disc():
    assert abs(torsion_error(0.1 * D)) < 1e-3


def test_disc_rule_meets_the_tall_rule_at_its_aspect():
    from femgran.fem.geometry import DISC_ASPECT, default_mesh_size

    for fine in (False, True):
        below, above = (default_mesh_size(D, DISC_ASPECT * D * (1 + s), fine) for s in (-1e-9, 1e-9))
        assert below == pytest.approx(above, rel=1e-6)
        # and it never coarsens as a disc gets thinner
        hs = [default_mesh_size(D, r * D, fine) for r in np.linspace(0.02, 0.7, 40)]
        assert np.all(np.diff(hs) >= -1e-15)


@pytest.mark.slow
def test_short_magnet_flexure_within_1e_3_at_default_settings():
    # the paper's 10 x 4 mm magnet: the default mesh's f_flex1 error is bounded by the step to a mesh
    # 1.5x finer, (f_h - f_h/1.5) / (1 - 1.5^-p), at p = 2: below the order observed from the default
    # down (2.86 over h, h/1.5, h/2.25 in benchmarks/bench_mesh_rule.py; the graded clamped edge), so
    # an upper bound; P2 converges from above (a conforming method: the step must be positive)
    from femgran.fem.geometry import default_mesh_size

    H = 4e-3
    _, modes, _ = magnet_modes(MagnetSpec(diameter=D, height=H), 8)
    f0 = modes.frequencies[modes.first("flexural")]
    assert modes.residuals.max() <= 1e-8
    h = default_mesh_size(D, H) / 1.5
    _, finer, _ = magnet_modes(MagnetSpec(diameter=D, height=H, mesh_size=h, edge_size=h / 8), 8)
    f1 = finer.frequencies[finer.first("flexural")]
    assert f1 < f0
    assert (f0 - f1) / (1 - 1.5**-2) / f1 < 1e-3


def test_torsion_converges_at_p2_rate():
    # torsion has no edge singularity: eigenvalue error O(h^4) for P2 (STYLE: fit log err vs log h)
    H = 20e-3
    hs = np.array([2.5e-3, 1.8e-3, 1.3e-3])
    errs = [abs(torsion_error(H, mesh_size=h, edge_size=0)) for h in hs]
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert slope > 3.5


@pytest.mark.parametrize("nu", [0.49, 0.499])
def test_p2_converges_near_incompressible(nu):
    # the exact torsional frequency does not depend on nu; P2 approaches it at its full rate
    mat = Material(160e9, nu, 7600.0)
    hs = np.array([2.5e-3, 1.6e-3])
    errs = np.array([abs(torsion_error(20e-3, mesh_size=h, material=mat)) for h in hs])
    assert np.log(errs[0] / errs[1]) / np.log(hs[0] / hs[1]) > 3.5
    assert errs[1] < 1e-3


def test_p1_warns_that_it_locks():
    mesh = build_cylinder_mesh(CylinderSpec(D, 10e-3, mesh_size=5e-3, order=1))
    with pytest.warns(UserWarning, match="lock"):
        assemble_elasticity(mesh, Material(160e9, 0.49, 7600.0), element_order=1)


@pytest.mark.parametrize("HD", [8.0, 12.0])
def test_slender_bending_matches_timoshenko(HD):
    H = HD * D
    _, modes, _ = magnet_modes(MagnetSpec(diameter=D, height=H), 4)
    f3d = modes.frequencies[modes.first("flexural")]
    ft = timoshenko_cantilever_frequencies(D, H, NDFEB, 1)[0]
    assert abs(f3d / ft - 1) < 0.02


def test_tall_magnet_is_slightly_stiffer_than_timoshenko():
    H = 4.294 * D
    _, modes, _ = magnet_modes(MagnetSpec(diameter=D, height=H), 4)
    ratio = modes.frequencies[modes.first("flexural")] / timoshenko_cantilever_frequencies(D, H, NDFEB, 1)[0]
    assert 1.0 < ratio < 1.01


def test_timoshenko_reference_limits():
    # slender limit = Euler-Bernoulli; static compliance of the beam FE = closed form
    H = 1.0
    EI = NDFEB.E * math.pi * (D / 2) ** 4 / 4
    rA = NDFEB.rho * math.pi * (D / 2) ** 2
    f_eb = 1.87510407**2 / (2 * math.pi) * math.sqrt(EI / rA) / H**2
    assert timoshenko_cantilever_frequencies(D, H, NDFEB, 1)[0] == pytest.approx(f_eb, rel=1e-4)
    assert timoshenko_tip_compliance(D, H, NDFEB) == pytest.approx(H**3 / (3 * EI), rel=1e-4)


# ----------------------------------------------------------------- modes: checks and classification


def test_pairs_checked_and_degenerate_pairs_clean():
    _, modes, _ = magnet_modes(MagnetSpec(diameter=D, height=30e-3), 6)
    assert modes.orthogonality_error < RESIDUAL_MAX
    i = modes.first("flexural")
    assert modes.polarisation[i:i + 2] in (("x", "z"), ("z", "x"))
    fx, fz = modes.fractions[i, :2]
    assert max(fx, fz) > 0.99 and min(fx, fz) < 1e-3
    assert modes.residuals.max() < 1e-3
    assert modes.kinds.count("torsional") >= 1 and modes.kinds.count("axial") >= 1


def test_free_body_six_zero_modes_and_free_free_torsion():
    H = 30e-3
    mesh = build_cylinder_mesh(CylinderSpec(D, H, mesh_size=2e-3))
    model = assemble_elasticity(mesh, NDFEB, clamp=())
    modes = solve_modes(model, 12)
    assert modes.kinds[:6] == ("rigid",) * 6
    assert np.all(modes.frequencies[:6] < 1e-4 * modes.frequencies[6])
    tors = modes.frequencies[modes.first("torsional")]
    assert tors == pytest.approx(NDFEB.shear_wave_speed / (2 * H), rel=2.5e-4)  # free-free: m c_T / (2H)


def _extreme_aspect_solves(HD, coarsen=None):
    from femgran.fem.geometry import default_mesh_size

    H = HD * D
    h = None if coarsen is None else coarsen * default_mesh_size(D, H)  # the edge grading scales with it
    _, modes, _ = magnet_modes(MagnetSpec(diameter=D, height=H, mesh_size=h), 3)
    assert np.all(np.isfinite(modes.frequencies)) and modes.residuals.max() < 1e-3
    assert modes.kinds[0] == "flexural"


@pytest.mark.parametrize("HD, coarsen", [(0.05, 2.0), (30.0, 1.5)])
def test_extreme_aspect_ratios_mesh_and_solve(HD, coarsen):
    """A 0.5 mm disc and a 300 mm rod mesh and solve, on meshes coarser than the default
    (26k / 41k DOF, 2 / 4 s; the default's 102k / 87k DOF: the slow test below)."""
    _extreme_aspect_solves(HD, coarsen)


@pytest.mark.slow
@pytest.mark.parametrize("HD", [0.05, 30.0])
def test_extreme_aspect_ratios_mesh_and_solve_at_default_settings(HD):
    _extreme_aspect_solves(HD)


def test_short_magnet_reported_as_it_is():
    # a bare clamped 10 x 4 mm magnet bends near 156 kHz, far above the paper's 22.7 kHz
    _, modes, _ = magnet_modes(MagnetSpec(diameter=D, height=4e-3), 4)
    assert 150e3 < modes.frequencies[modes.first("flexural")] < 162e3


def test_glue_layer_softens():
    f_clamped = magnet_modes(MagnetSpec(diameter=D, height=20e-3), 3)[1].frequencies[0]
    f_glue = magnet_modes(MagnetSpec(diameter=D, height=20e-3, support="glue", glue_thickness=0.2e-3), 3)[1]
    assert f_glue.frequencies[0] < 0.95 * f_clamped


# ----------------------------------------------------------------- I/O, cache, pictures


def test_mesh_cache_reuses_and_rebuilds_corrupted(tmp_path, monkeypatch):
    from femgran.fem.meshing import cache_dir

    monkeypatch.setenv("FEMGRAN_CACHE_DIR", str(tmp_path / "cache"))  # an empty cache of its own
    spec = CylinderSpec(D, 10e-3, mesh_size=4e-3)
    m1 = mesh_cylinder(spec)
    files = sorted((cache_dir() / "meshes").glob("*.vtu"))
    assert len(files) == 1
    m2 = mesh_cylinder(spec)
    assert np.array_equal(m1.tets, m2.tets)
    files[0].write_bytes(files[0].read_bytes()[:200])  # truncate: corrupted
    m3 = mesh_cylinder(spec)
    assert m3.points.shape == m1.points.shape


def test_save_load_roundtrip(tmp_path):
    mesh = build_cylinder_mesh(CylinderSpec(D, 10e-3, mesh_size=4e-3, glue_thickness=1e-3))
    save_mesh(mesh, tmp_path / "m.vtu")
    back = load_mesh(tmp_path / "m.vtu")
    assert np.allclose(back.points, mesh.points) and np.array_equal(back.tets, mesh.tets)
    assert {k: v.shape for k, v in back.facets.items()} == {k: v.shape for k, v in mesh.facets.items()}
    assert all(np.array_equal(back.volumes[k], mesh.volumes[k]) for k in mesh.volumes)


@pytest.mark.parametrize("name", ["tall", "short"])
def test_preset_mesh_regenerates(name):
    """The committed preset meshes (meshes/) are what today's mesh rule builds: same nodes, same volume."""
    import json
    from pathlib import Path

    from femgran.fem.magnet import short_magnet, tall_magnet

    folder = Path(__file__).resolve().parents[1] / "meshes"
    entry = json.loads((folder / "presets.json").read_text())[name]
    stored = load_mesh(folder / entry["file"])
    spec = {"tall": tall_magnet, "short": short_magnet}[name]()
    assert (spec.diameter, spec.height) == (entry["diameter_m"], entry["height_m"])
    fresh = build_cylinder_mesh(spec.cylinder())
    assert fresh.points.shape[0] == stored.points.shape[0] == entry["nodes"]
    assert fresh.tets.shape[0] == stored.tets.shape[0] == entry["elements"]
    # the same mesh written and read back (VTU keeps float64): its volume to round-off
    assert fresh.volume() == pytest.approx(stored.volume(), rel=1e-9)


@pytest.mark.pyvista
def test_mode_png_is_not_blank(tmp_path):
    from PIL import Image

    from femgran.fem.export import write_mode_vtu
    from femgran.report.modeshapes import render_mode_png

    model, modes, _ = magnet_modes(MagnetSpec(diameter=D, height=20e-3, mesh_size=4e-3), 2)
    render_mode_png(model, modes.shapes[:, 0], tmp_path / "m.png", title="mode")
    img = np.asarray(Image.open(tmp_path / "m.png").convert("RGB")).astype(float)
    non_white = np.mean(np.any(img < 240, axis=2))
    assert 0.02 < non_white < 0.9 and img.std() > 10
    write_mode_vtu(model, modes.shapes[:, 0], tmp_path / "m.vtu")
    import meshio

    back = meshio.read(tmp_path / "m.vtu")
    assert back.point_data["displacement"].shape == (model.mesh.points.shape[0], 3)


def test_gmsh_from_worker_threads_and_processes():
    import concurrent.futures as cf
    import multiprocessing as mp

    spec = CylinderSpec(D, 10e-3, mesh_size=4e-3)
    ref = build_cylinder_mesh(spec).points.shape
    with cf.ThreadPoolExecutor(2) as ex:
        shapes = [f.result().points.shape for f in [ex.submit(build_cylinder_mesh, spec) for _ in range(2)]]
    with cf.ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as ex:
        shapes.append(ex.submit(build_cylinder_mesh, spec).result().points.shape)
    assert shapes == [ref] * 3


def test_gmsh_prints_nothing(capfd):
    build_cylinder_mesh(CylinderSpec(D, 10e-3, mesh_size=4e-3))
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_pardiso_library_is_searched_for_once(monkeypatch):
    """pypardiso globs the environment for MKL on every solver it makes unless PYPARDISO_MKL_RT names it:
    the first solver femgran makes names it, so later ones (and worker processes) skip the search."""
    pytest.importorskip("pypardiso")
    import glob

    from femgran.fem.solvers import pardiso_solver

    monkeypatch.setenv("PYPARDISO_MKL_RT", "")
    monkeypatch.delenv("PYPARDISO_MKL_RT")
    pardiso_solver()
    assert os.path.exists(os.environ["PYPARDISO_MKL_RT"])
    searched = []
    monkeypatch.setattr(glob, "glob", lambda *a, **k: searched.append(a) or [])
    pardiso_solver(2).free_memory(everything=True)
    assert searched == []
