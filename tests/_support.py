"""Test support shared by the test modules: tolerances, the paper's printed matrices, helpers.

Imported as ``from _support import ...`` (pytest puts ``tests/`` on ``sys.path``); fixtures live
in ``conftest.py``. Nothing here is collected as a test.

Tolerances come from what a number is, not from one machine's round-off (BLAS builds, thread
counts and ARPACK start vectors move the last digits):

* :data:`LATTICE_RTOL` -- lattice quantities (dense eigen solves of the 6-DOF cell, root finding,
  finite-chain solves): relative;
* :data:`FEM_RTOL` -- finite-element quantities at a fixed mesh, far below any mesh's
  discretisation error (an error estimate, where one is stated, is the bound instead);
* :data:`ROUNDOFF` -- identities that hold in exact arithmetic (symmetry, quantities that are
  exactly zero, a closed form evaluated two ways): an absolute bound of this size times the
  quantity's scale.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np

__all__ = ["LATTICE_RTOL", "FEM_RTOL", "ROUNDOFF", "RESIDUAL_MAX", "SOLVED_ZERO", "omega2_sorted", "paper_Ds", "paper_DH",
           "public_meshes"]

ROOT = Path(__file__).resolve().parents[1]

LATTICE_RTOL = 1e-7
FEM_RTOL = 1e-5
ROUNDOFF = 1e-12
#: an eigenpair's backward error, a round-off diagnostic: bounded well below the solver's own
#: acceptance (femgran.fem.modes.BACKWARD_ERROR_MAX = 1e-8), not at one machine's value
RESIDUAL_MAX = 1e-9


def omega2_sorted(bands, plane, omega0):
    """Omega^2 = (omega / omega0)^2 of one plane, shape (nk, 3)."""
    f = bands.in_plane(plane).frequencies
    return (2 * math.pi * f / omega0) ** 2


def paper_Ds(q, eta1, eta2, eta3, p):
    """The paper's sagittal dynamical matrix D^s (eq. 5), typed as printed."""
    s, c = np.sin(q), np.cos(q)
    return np.array([
        [-4 * eta1 * s**2 - eta2, 0, eta2],
        [0, -4 * s**2 - eta3, 4j * s * c],
        [eta2 * p, -4j * p * s * c, -4 * p * c**2 - eta2 * p],
    ])


def paper_DH(q, eta2, eta4, eta5, p):
    """The paper's horizontal dynamical matrix D^H (eq. 6), typed as printed."""
    s, c = np.sin(q), np.cos(q)
    return np.array([
        [-4 * s**2 - eta2, eta2, 4j * s * c],
        [eta2 * p, -4 * eta4 * p * s**2 - eta2 * p, 0],
        [-4j * p * s * c, 0, -4 * p * c**2 - eta5 * p],
    ])


def _load(path: Path, name: str):
    """A module from a file, without putting its folder on ``sys.path``."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: the gmsh meshes of the public benchmarks (plate, sphere, rod as user ``.msh`` files). The one
#: copy is ``benchmarks/public_meshes.py``, shared with the benchmark scripts that import it.
public_meshes = _load(ROOT / "benchmarks" / "public_meshes.py", "femgran_tests_public_meshes")

#: a quantity that is zero in exact arithmetic but computed through a sparse factorisation (the
#: asymmetry of a compliance C = G K^-1 G^T, say): eps x cond(K), cond ~1e7 for these meshes
SOLVED_ZERO = 1e-9
