"""Craig–Bampton against the free-interface reduction: both converge to the same coupled bands."""

import math

import numpy as np
import pytest
from _support import SOLVED_ZERO

from femgran.lattice.contact import paper_setup
from femgran.coupling.cells import coupled_cell, craig_bampton_cell
from femgran.fem.compliance import interface_compliance
from femgran.fem.magnet import build_magnet, tall_magnet
from femgran.fem.modes import solve_modes
from femgran.fem.reduction import craig_bampton, reduce_magnet
from femgran.lattice import solve_bands

pytestmark = pytest.mark.gmsh


# the tall magnet on a 3 mm mesh (11k DOF; the default is 24k): both sides of each comparison are
# built on the same mesh, so the identities and the reductions' convergence hold on any mesh
# (Craig-Bampton measured 1.74e-3 / 3.2e-4 / 1.5e-5 here, 1.76e-3 / 3.3e-4 / 1.8e-5 at the default)
COARSE = 3e-3


def test_static_condensation_is_the_face_compliance():
    model, _ = build_magnet(tall_magnet(mesh_size=COARSE), cache=False)
    cb = craig_bampton(model, 0)
    C0 = interface_compliance(model).matrix
    np.testing.assert_allclose(np.linalg.inv(cb.K), C0, rtol=1e-8, atol=SOLVED_ZERO * np.abs(C0).max())


def test_craig_bampton_and_free_interface_agree():
    # both reductions converge to the same coupled bands (tall magnet, Hertzian contact).
    # Measured, bands above 100 Hz against the free-interface form with 24 modes:
    # Craig-Bampton 1.8e-3 (2 modes), 3.3e-4 (6), 6.8e-5 (14), 1.8e-5 (24); below 100 Hz the
    # difference is round-off of a cell spanning 1 Hz to 190 kHz (7e-4 Hz)
    s = paper_setup()
    model, _ = build_magnet(tall_magnet(mesh_size=COARSE), cache=False)
    modes = solve_modes(model, 30)
    ic = interface_compliance(model)
    k = np.linspace(0, math.pi / s.lattice_constant, 9)
    ref = np.sort(solve_bands(coupled_cell(s, reduce_magnet(ic, modes, n_modes=24)), k).frequencies, axis=1)[:, :8]
    sel = ref > 100.0
    errs = []
    for m in (2, 6, 24):
        f = np.sort(solve_bands(craig_bampton_cell(s, craig_bampton(model, m)), k).frequencies, axis=1)[:, :8]
        errs.append(np.max(np.abs(f - ref)[sel] / ref[sel]))
        assert np.max(np.abs(f - ref)[~sel]) < 1e-2
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-4
