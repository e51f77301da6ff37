"""The face compliance and interface modes by harmonics (fem/section_interface.py) against closed forms, a direct
harmonic solve on the section, and the 3D model; its use by solve_magnet and the study's plan."""

import math
from dataclasses import replace

import numpy as np
import pytest

from femgran.fem.compliance import INTERFACE_DOFS
from femgran.fem.magnet import MagnetSpec
from femgran.fem.section_interface import section_interface
from femgran.fem.solution import MagnetSolution, magnet_inputs, solve_magnet
from femgran.materials import NDFEB

TORSION = INTERFACE_DOFS.index("theta_y")


@pytest.fixture(scope="module")
def rod():
    """A slender clamped magnet, both ways (the 3D model on its default mesh)."""
    spec = MagnetSpec(diameter=6e-3, height=30e-3)
    return spec, solve_magnet(spec, 30e3, method="axisymmetric"), solve_magnet(spec, 30e3)


def test_twist_is_saint_venant_torsion_exactly():
    """A torque spread as (z, 0, -x) / J on the top of a clamped circular shaft is Saint-Venant torsion:
    no warping, theta = T H / (G J), which the section's polynomial space holds exactly."""
    spec = MagnetSpec(diameter=10e-3, height=20e-3)
    si = section_interface(spec, 20e3)
    R, G = 5e-3, NDFEB.E / (2 * (1 + NDFEB.nu))
    assert si.static[TORSION, TORSION] == pytest.approx(spec.height / (G * math.pi * R**4 / 2), rel=1e-7)
    # the twist's lowest mode: a clamped-free shaft's fundamental torsion, c_T / (4 H), c_T = sqrt(G / rho)
    twist = [w / (2 * math.pi) for w, p, g in zip(si.omega, si.planes, si.gains) if abs(g[TORSION]) > 0]
    assert twist[0] == pytest.approx(math.sqrt(G / NDFEB.rho) / (4 * spec.height), rel=1e-6)


def test_slender_limits(rod):
    """A slender rod: axial compliance H / (E A) and the cantilever's H^3 / (3 E I) + H / (k G A) (Timoshenko,
    k = 6 (1 + nu) / (7 + 6 nu)), the clamped base's Poisson constraint a correction of order D / H."""
    spec, axi, _ = rod
    R, E, nu = spec.diameter / 2, NDFEB.E, NDFEB.nu
    A, I, G = math.pi * R**2, math.pi * R**4 / 4, E / (2 * (1 + nu))
    C = np.diag(axi.compliance.static)
    assert C[1] == pytest.approx(spec.height / (E * A), rel=0.02)
    k = 6 * (1 + nu) / (7 + 6 * nu)
    assert C[0] == pytest.approx(spec.height**3 / (3 * E * I) + spec.height / (k * G * A), rel=0.03)


def test_matches_the_3d_model(rod):
    """The same magnet by the 3D model (P2 tetrahedra, f1 error ~1e-4): compliance, its second-order term,
    f1 and the dynamic and reduced flexibilities below the first mode agree to its discretisation error."""
    spec, axi, full = rod
    assert axi.method == "axisymmetric" and full.method == "3d"
    assert axi.f_flex1_Hz == pytest.approx(full.f_flex1_Hz, rel=1e-3)
    assert np.diag(axi.compliance.static) == pytest.approx(np.diag(full.compliance.static), rel=2e-3)
    assert np.diag(axi.compliance.static2) == pytest.approx(np.diag(full.compliance.static2), rel=3e-3)
    for f in (0.2 * full.f_flex1_Hz, 0.7 * full.f_flex1_Hz, 1.5 * full.f_flex1_Hz):
        a, b = np.diag(axi.compliance.dynamic(f)[0]), np.diag(full.compliance.dynamic(f)[0])
        assert a == pytest.approx(b, rel=1e-2)
        assert np.diag(axi.reduced.flexibility_matrix(f)) == pytest.approx(
            np.diag(full.reduced.flexibility_matrix(f)), rel=1e-2)
    # every gain in its own plane: u_x, u_y sagittal; u_z, theta_y horizontal
    for g, p in zip(axi.reduced.gains, axi.reduced.planes):
        assert np.count_nonzero(g) == 1
        assert (np.flatnonzero(g)[0] in (0, 1)) == (p == "sagittal")


def test_mode_acceleration_against_a_direct_section_solve():
    """C(omega) by the retained modes and the second-order static term against (K_1 - omega^2 M)^-1 b solved
    directly on the section, below and above the first flexural mode up to the study's range (the cut-off / 2.5):
    an independent route. The truncation error grows as (omega / omega_m)^4: 2e-6 at cut-off / 2.5 here."""
    from scipy.sparse.linalg import spsolve

    from femgran.fem.axisymmetric import _assemble, _reduction, _section_of
    from femgran.fem.section_interface import _face_loads

    spec = MagnetSpec(diameter=8e-3, height=24e-3, support="glue")
    si = section_interface(spec, 40e3)
    mesh, p, glue = _section_of(spec, None, None, loaded_top=True)
    sec = _assemble(mesh, p, spec.material, glue)
    wr, _ = _face_loads(mesh, p, sec.n_scalar)
    R = spec.diameter / 2
    b = np.zeros(3 * sec.n_scalar)
    b[0::3], b[1::3] = wr / R**2, -wr / R**2
    keep, T = _reduction(sec, 1)
    K, M = (T.T @ sec.stiffness(1) @ T).tocsr(), (T.T @ sec.mass() @ T).tocsr()
    from femgran.fem.compliance import InterfaceCompliance

    ic = InterfaceCompliance("face", si.static, si.static2, si.omega, si.gains, None, np.zeros((4, 4)))
    f1 = si.f_flex1_Hz
    for f in (0.5 * f1, 1.5 * f1, 40e3 / 2.5):
        w2 = (2 * math.pi * f) ** 2
        x = spsolve((K - w2 * M).tocsc(), T.T @ b)
        direct = (T.T @ b) @ x / math.pi
        assert ic.dynamic(f)[0][0, 0] == pytest.approx(direct, rel=1e-5)


def test_the_list_reaches_a_stubby_magnets_first_flexural_mode():
    """A 10 x 4 mm magnet bends first at ~156 kHz, far above the study's cut-off: the list reaches it, as
    the 3D model's first solve does, and is complete up to it (each harmonic-1 eigenvalue twice)."""
    spec = MagnetSpec(diameter=10e-3, height=4e-3)
    sol = solve_magnet(spec, 37.5e3, method="axisymmetric")
    assert sol.f_flex1_Hz == pytest.approx(155.9e3, rel=2e-3)
    assert sol.frequencies[-1] >= sol.f_flex1_Hz and np.all(np.diff(sol.frequencies) >= 0)
    back = MagnetSolution.from_record(*sol.to_record()).check()
    assert back.method == "axisymmetric" and back.reduced.planes == sol.reduced.planes
    # the reduced magnet's modal sum stays below the static compliance it is a part of (the residual >= 0)
    assert np.all(sol.reduced.residual >= 0)


def test_refusals_and_the_cache_key():
    with pytest.raises(ValueError, match="3D model"):
        solve_magnet(MagnetSpec(diameter=10e-3, height=4e-3, top="bead-bonded"), 10e3, method="axisymmetric")
    with pytest.raises(ValueError, match="method must be one of"):
        solve_magnet(MagnetSpec(diameter=10e-3, height=4e-3), 10e3, method="2d")
    spec = MagnetSpec(diameter=10e-3, height=20e-3)
    # the 3D model's keys are those from before the method existed; the section's name its discretisation and
    # version, so a change to either never reuses a stale entry
    import femgran.fem.section_interface as si_mod
    from femgran._cache import result_key

    assert "method" not in magnet_inputs(spec, 1e4, 4, True)
    key = result_key("magnet-solution", magnet_inputs(spec, 1e4, 4, True, "axisymmetric"))
    fine = result_key("magnet-solution", magnet_inputs(replace(spec, resolution="fine"), 1e4, 4, True, "axisymmetric"))
    assert key != fine
    version = si_mod.SECTION_INTERFACE_VERSION
    try:
        si_mod.SECTION_INTERFACE_VERSION = version + 1
        assert result_key("magnet-solution", magnet_inputs(spec, 1e4, 4, True, "axisymmetric")) != key
    finally:
        si_mod.SECTION_INTERFACE_VERSION = version


def test_the_paper_scene_searches_by_harmonics(tmp_path):
    """The sweep, the joint grid and the conventions' bare magnets are solved by harmonics (the scene's own magnets
    and the bead-top searches 3D); [mesh] search_method = "3d" gives them back to the 3D model."""
    from femgran._cache import ResultCache
    from femgran.study import default_scene_path, parse_scene, plan_scene

    text = default_scene_path().read_text()
    cache = ResultCache(tmp_path)
    methods = {}
    for j in plan_scene(parse_scene(text), cache).fem_jobs:
        methods.setdefault(j.role, set()).add(j.method)
    assert methods["joint"] == methods["sweep"] == methods["convention"] == {"axisymmetric"}
    assert methods["magnet"] == methods["error"] == {"3d"}
    text3 = text.replace("[mesh]\n", '[mesh]\nsearch_method = "3d"\n')
    assert {j.method for j in plan_scene(parse_scene(text3), cache).fem_jobs} == {"3d"}


def test_coupled_bands_on_the_section_magnet_match_the_3d_ones(rod):
    """The chain's Bloch bands on the magnet reduced by harmonics and by the 3D model: the same bands to the
    models' discretisation error. The section's gains are exactly plane-pure, so its coupled blocks have a
    real gauge and larger than a bead's plane go to LAPACK (bands.JACOBI_MAX_SIZE), the 3D ones (gains with
    1e-5 of mesh asymmetry) through the complex Hermitian solver: both routes are checked against each other."""
    from femgran.coupling.cells import coupled_cell
    from femgran.lattice import analyse_dispersion
    from femgran.lattice.contact import paper_setup

    _, axi, full = rod
    setup = paper_setup()
    a = analyse_dispersion(coupled_cell(setup, axi.reduced), nk=41, planes=["sagittal"]).bands.in_plane("sagittal")
    b = analyse_dispersion(coupled_cell(setup, full.reduced), nk=41, planes=["sagittal"]).bands.in_plane("sagittal")
    n = min(a.frequencies.shape[1], b.frequencies.shape[1], 4)
    assert a.frequencies[:, :n] == pytest.approx(b.frequencies[:, :n], rel=2e-3)


def test_lapack_and_jacobi_agree_on_the_section_magnets_coupled_blocks(rod, monkeypatch):
    """The coupled cell on the section magnet (real-gauged blocks of 3 bead DOFs plus its plane's modes): LAPACK's
    omega^2 (the default above JACOBI_MAX_SIZE) equal batched Jacobi's to round-off of the largest. LAPACK's
    accuracy is absolute: a bead's acoustic twist branch near k = 0 (omega^2 ~ 1e-17 of the top) keeps only
    that, as it always had on the 3D magnets' cells (complex Hermitian eigh); Jacobi's is relative."""
    from femgran.coupling.cells import coupled_cell
    from femgran.lattice import bands as bands_mod
    from femgran.lattice import solve_bands
    from femgran.lattice.contact import paper_setup

    cell = coupled_cell(paper_setup(), rod[1].reduced)
    k = np.linspace(1e-3, math.pi, 60)
    lapack = solve_bands(cell, k)
    monkeypatch.setattr(bands_mod, "JACOBI_MAX_SIZE", 10**6)
    jacobi = solve_bands(cell, k)
    for p in lapack.plane_names:
        a, b = lapack.in_plane(p).frequencies ** 2, jacobi.in_plane(p).frequencies ** 2
        assert a == pytest.approx(b, rel=1e-8, abs=1e-13 * a.max())


def test_a_nearly_incompressible_scene_magnet_is_refused_with_the_scenes_remedy():
    """search_method axisymmetric and a magnet within 5e-8 of nu = 0.5: refused at parse time, naming the remedy;
    the 3D model takes it, and a scene without the hypothesis test (no search) is not refused."""
    from femgran.study import SceneError, default_scene_path, parse_scene

    text = default_scene_path().read_text().replace('name = "tall"\n', 'name = "tall"\nnu = 0.49999999\n', 1)
    with pytest.raises(SceneError, match='search_method = "3d"'):
        parse_scene(text)
    parse_scene(text.replace("[mesh]\n", '[mesh]\nsearch_method = "3d"\n'))
    parse_scene(text.replace('"chain-spectrum", "hypothesis"]', '"chain-spectrum"]'))


def test_the_conventions_bare_searches_by_harmonics(tmp_path):
    """The paper-convention search's f_flex1 of a bare 4 mm disc by harmonics equals the 3D model's within the
    search mesh's error (h = 1 mm: ~1e-3), under its own cache key; a bead top is still solved in 3D."""
    from femgran._cache import ResultCache
    from femgran.study.conventions import by_harmonics, cached_f_flex1, variant_spec

    cache = ResultCache(tmp_path)
    spec = variant_spec("glue", 8e-3, 4e-3, mesh_size=1e-3)
    f_axi, solved = cached_f_flex1(spec, cache, "axisymmetric")
    f_3d, solved_3d = cached_f_flex1(spec, cache, "3d")
    assert solved and solved_3d  # two entries: the methods do not share a key
    assert f_axi == pytest.approx(f_3d, rel=5e-3)
    assert cached_f_flex1(spec, cache, "axisymmetric") == (f_axi, False)
    assert not by_harmonics(variant_spec("bead-mass", 8e-3, 4e-3), "axisymmetric")
    assert by_harmonics(spec, "axisymmetric") and not by_harmonics(spec, "3d")


def test_bad_cut_offs_and_an_incomplete_list_fail_loudly(monkeypatch):
    """A cut-off that is not a finite frequency >= 0 is refused (both methods); a harmonic whose eigenpair cap ends
    below the cut-off raises instead of returning a list claimed complete."""
    import femgran.fem.section_interface as si_mod
    from femgran.errors import ComputationError

    spec = MagnetSpec(diameter=10e-3, height=20e-3)
    for bad in (float("nan"), float("inf"), -1.0, True):
        for method in ("3d", "axisymmetric"):
            with pytest.raises(ValueError, match="cut-off"):
                solve_magnet(spec, bad, method=method)
    monkeypatch.setattr(si_mod, "_MAX_PAIRS", 8)
    with pytest.raises(ComputationError, match="lower the cut-off"):
        solve_magnet(spec, 1e6, method="axisymmetric")
