"""Near-incompressible P2: the locking-free P2-P0 formulation against converged values and limits."""

import numpy as np
import pytest

from femgran.fem import CylinderSpec, assemble_elasticity, build_cylinder_mesh, mesh_cylinder
from femgran.fem.elasticity import NU_LOCK
from femgran.fem.magnet import MagnetSpec
from femgran.fem.modes import solve_modes
from femgran.materials import NDFEB, Material

pytestmark = pytest.mark.gmsh
D, H = 10e-3, 20e-3

#: Converged f_flex1 [Hz] of the clamped D10 x H20 cylinder (E 160 GPa, rho 7600): Richardson
#: extrapolation of P2-P0 at h = 1.0, 0.8, 0.65 mm (default edge grading; observed order 1.85),
#: computed once (about 30 min on 2 cores; the 0.65 mm mesh has 250k DOF) by the study behind
#: benchmarks/bench_locking.py, whose table shows the same convergence. Cross-checks: displacement P2 on the
#: same meshes extrapolates to 14684.98 / 14706.95 Hz (+7e-5 / +9e-5, from above); the 0.499 value
#: matches an independent p-converged one (displacement P2 at default settings is 0.68 % above it).
REFERENCE_HZ = {0.49: 14683.97, 0.499: 14705.56}


def material(nu):
    return Material(E=160e9, nu=nu, rho=7600.0)


def clamped_mesh(mesh_size=None):
    """The clamped cylinder's mesh (default settings unless a size is given; grading scales with it)."""
    return mesh_cylinder(MagnetSpec(diameter=D, height=H, mesh_size=mesh_size).cylinder())


def f_flex(mesh, nu, formulation="auto"):
    model = assemble_elasticity(mesh, material(nu), formulation=formulation)
    return solve_modes(model, 4).first_flexural_Hz(), model


@pytest.mark.parametrize("nu", [0.49, 0.499])
def test_default_settings_near_converged_and_locking_removed(nu):
    """Default settings of a magnet of that material: P2-P0 on a 0.7x finer mesh, within 1e-3 of converged."""
    spec = MagnetSpec(diameter=D, height=H, material=material(nu))
    assert spec.cylinder().mesh_size == pytest.approx(0.7 * MagnetSpec(diameter=D, height=H).cylinder().mesh_size)
    mesh = mesh_cylinder(spec.cylinder())
    f, model = f_flex(mesh, nu)
    assert model.formulation == "P2-P0"
    f_disp, _ = f_flex(mesh, nu, "displacement")
    err, err_disp = f / REFERENCE_HZ[nu] - 1, f_disp / REFERENCE_HZ[nu] - 1
    # measured: P2-P0 -7.8e-4 (0.49) / -7.7e-4 (0.499) at 0.7x (-1.15e-3 / -1.09e-3 at the standard size);
    # displacement P2 on the same mesh is too stiff (locking)
    assert abs(err) < 1e-3
    assert err_disp > 2 * abs(err)


def test_no_locking_in_the_incompressible_limit():
    # on a fixed mesh a locking-free method has a finite limit as nu -> 1/2; displacement P2
    # stiffens without bound (its error grows like lam / mu). The physical change of f between
    # these nu is ~2e-4 (df/dnu ~ 0.16 f, from the converged values).
    mesh = clamped_mesh(3e-3)
    f = {(nu, form): f_flex(mesh, nu, form)[0] for nu in (0.499, 0.49999) for form in ("P2-P0", "displacement")}
    drift = f[0.49999, "P2-P0"] / f[0.499, "P2-P0"] - 1
    drift_disp = f[0.49999, "displacement"] / f[0.499, "displacement"] - 1
    assert abs(drift) < 5e-4
    assert drift_disp > 20 * abs(drift)


def test_compressible_magnets_unchanged():
    # nu = 0.24 (NdFeB) is below the threshold: the assembly is the standard one, bit for bit
    assert NDFEB.nu <= NU_LOCK
    mesh = clamped_mesh(3e-3)
    auto = assemble_elasticity(mesh, NDFEB)
    std = assemble_elasticity(mesh, NDFEB, formulation="displacement")
    assert auto.formulation == "displacement" and auto.formulations == {"magnet": "displacement"}
    assert np.array_equal(auto.K.indptr, std.K.indptr) and np.array_equal(auto.K.data, std.K.data)
    f_auto = solve_modes(auto, 4).first_flexural_Hz()
    f_std = solve_modes(std, 4).first_flexural_Hz()
    assert abs(f_auto / f_std - 1) < 1e-6


def test_per_group_choice_and_p1():
    mesh = build_cylinder_mesh(CylinderSpec(D, 8e-3, mesh_size=3e-3, glue_thickness=0.5e-3))
    pad = Material(E=10e6, nu=0.499, rho=1100.0)
    model = assemble_elasticity(mesh, {"magnet": NDFEB, "glue": pad})
    assert model.formulations == {"magnet": "displacement", "glue": "P2-P0"}
    assert model.formulation == "displacement+P2-P0"
    # P1 keeps the displacement form (and its warning); P2-P0 is refused for it
    mesh1 = build_cylinder_mesh(CylinderSpec(D, 8e-3, mesh_size=3e-3, order=1))
    with pytest.warns(UserWarning, match="lock"):
        assert assemble_elasticity(mesh1, pad, element_order=1).formulation == "displacement"
    with pytest.raises(ValueError, match="element order 2"):
        assemble_elasticity(mesh1, pad, element_order=1, formulation="P2-P0")


def test_free_body_six_zero_modes_and_semidefinite():
    import scipy.sparse.linalg as sla

    mesh = build_cylinder_mesh(CylinderSpec(D, 5e-3, mesh_size=5e-3))
    model = assemble_elasticity(mesh, material(0.499), clamp=())
    std = assemble_elasticity(mesh, material(0.499), clamp=(), formulation="displacement")
    assert model.formulation == "P2-P0"
    K, M = model.K, model.M
    assert abs(K - K.T).max() <= 1e-14 * abs(K).max()
    # the lowest eigenvalues of K x = w^2 M x (shift-invert below zero, plain LU: no definiteness assumed)
    lam = np.sort(sla.eigsh(K, k=10, M=M, sigma=-1e6, which="LM", return_eigenvectors=False))
    scale = (K.diagonal() / M.diagonal()).max()  # Rayleigh quotients: <= the largest eigenvalue
    # the rigid modes' eigenvalues are zero in exact arithmetic (measured ~2e-18 of the scale): bounded at
    # 1e-9 of it, an ARPACK/LAPACK-independent bound still 5000x below the first elastic one (5.5e-6)
    zero = np.abs(lam) <= 1e-9 * scale
    assert zero.sum() == 6 and np.all(zero[:6]) and lam.min() >= -1e-9 * scale
    assert lam[6] > 1e-8 * scale  # the first elastic mode stands far clear of round-off
    # the projection only removes volumetric energy: K_std - K = lam int ((I - Pi0) div u)^2 >= 0
    diff = np.linalg.eigvalsh((std.K - K).toarray())
    assert diff.min() >= -1e-8 * np.abs(diff).max()  # zero to LAPACK's round-off (measured -1e-16)
