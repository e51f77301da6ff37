"""A magnet's face compliance and interface modes from its meridional section (the axisymmetric method).

The face coupling's four averages (:mod:`femgran.fem.compliance`: the top face's mean u_x, u_y, u_z
and its least-squares twist theta_y about the axis y) each see one circumferential harmonic only:

* u_y (axial) and theta_y (twist): harmonic 0 -- the mean of W over the top, and
  theta_y = int u_theta r dA / J with J = pi R^4 / 2;
* u_x and u_z (lateral): harmonic 1, its cos and its sin family -- the mean of
  u_x = U cos^2 theta - V sin^2 theta is int (U - V) r dr / R^2.

Harmonics n >= 2 have no average over the face: their modes are listed (frequencies and kinds) but
carry no gains. Each harmonic's 3D field has the energy of its section field times c = 2 pi (n = 0)
or pi (n >= 1), so with section solves x = K_n^-1 b of the section load b of an average,

    C0 = b . x / c,   C1 = x^T M x / c,   g_j = b . X_j / sqrt(c)

for the section's M-normalised eigenvectors X_j: the same C0, C1 = X^T M X and modal gains as the 3D
model's (:func:`~femgran.fem.compliance.interface_compliance`), which the mode-acceleration C(omega)
and the reduced magnet are built from. The face loads are integrated exactly on the section's
p-order edges (its top line is a grid line), the rows graded toward the top as toward the clamped base: the
uniform load's edge is singular. Only the bare magnet (free top), clamped or on its
glue layer, is a body of revolution solved here.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .._parallel import one_blas_thread
from ..errors import ComputationError
from .axisymmetric import (CORNER_LEVELS, CORNER_RATIO, DEFAULT_SECTION_ORDER, FINE_SECTION_ORDER, MAX_HARMONIC,
                           SECTION_BACKEND, SECTION_SIZE_FACTOR, _assemble, _harmonic_modes, _kinds, _reduction,
                           _section_of, _section_shares)

__all__ = ["SectionInterface", "section_interface", "section_key", "SECTION_INTERFACE_VERSION"]

#: Bumped with any change to what section_interface returns for the same inputs (the cache keys carry it).
SECTION_INTERFACE_VERSION = 1

#: Eigenpairs asked of a harmonic at first, doubled until its highest reaches the cut-off.
_START_PAIRS = 8
#: The most eigenpairs one harmonic is solved for (the 3D model's cap on the whole magnet is the same order).
_MAX_PAIRS = 256


@dataclass(frozen=True, eq=False)
class SectionInterface:
    """What the study keeps of a magnet solved by harmonics: every mode up to the cut-off, and the face
    coupling's static compliance and modal gains (SI; interface order u_x, u_y, u_z, theta_y).

    Attributes
    ----------
    frequencies : ndarray
        Every 3D mode up to f_top = max(cut-off, the first flexural frequency) [Hz], ascending (each n >= 1
        eigenvalue twice).
    harmonics : tuple of int
        Each mode's circumferential harmonic.
    kinds, polarisation : tuple of str
        As the 3D classification's (``flexural`` / ``torsional`` / ``axial`` / ``other``; ``x`` / ``z`` / ``""``).
    f_flex1_Hz : float
    static, static2 : ndarray, shape (4, 4)
        C0 and the second-order static term C1 (diagonal: the averages do not couple on a body of revolution).
    omega : ndarray, shape (m,)
        The modes of harmonics 0 and 1 [rad/s] up to the list's top (max of the cut-off and the first flexural
        mode), each harmonic-1 pair twice, ascending, and of each average the first mode above it.
    gains : ndarray, shape (m, 4)
        Their interface gains g_j (3D mass-normalised).
    planes : tuple of str
        Each of those modes' plane (``sagittal``: u_x, u_y; ``horizontal``: u_z, theta_y).
    ndof : int
        Free unknowns of harmonic 1, the largest system solved (the 3D model's ``ndof`` counts its free unknowns).
    order : int
        The section's element order p.
    wall_s : float
        Wall time of the whole solve [s].
    """

    frequencies: np.ndarray
    harmonics: tuple
    kinds: tuple
    polarisation: tuple
    f_flex1_Hz: float
    static: np.ndarray
    static2: np.ndarray
    omega: np.ndarray
    gains: np.ndarray
    planes: tuple
    ndof: int
    order: int
    wall_s: float


def section_key(spec, loaded_top: bool = True) -> dict:
    """What sets a spec's section solve beyond the spec itself, for its cache key: the version, the order of its
    resolution, the size factor and the corner grading (``loaded_top``: graded toward the top too, as
    :func:`section_interface` solves; False: as the modes' f1 alone)."""
    return {"version": SECTION_INTERFACE_VERSION,
            "order": FINE_SECTION_ORDER if spec.resolution == "fine" else DEFAULT_SECTION_ORDER,
            "size_factor": SECTION_SIZE_FACTOR, "corner_levels": CORNER_LEVELS, "corner_ratio": CORNER_RATIO,
            "loaded_top": bool(loaded_top), "start_pairs": _START_PAIRS, "max_pairs": _MAX_PAIRS}


def _face_loads(mesh, order: int, n_scalar: int) -> tuple[np.ndarray, np.ndarray]:
    """int phi_i r dr and int phi_i r^2 dr over the section's top line (the magnet's top face), per scalar DOF."""
    from skfem import ElementQuad1, ElementQuad2, ElementQuadP, FacetBasis, LinearForm, MeshQuad

    m = MeshQuad.init_tensor(mesh.r, mesh.z)  # the mesh _assemble numbers its DOFs on
    element = {1: ElementQuad1, 2: ElementQuad2}.get(order, lambda: ElementQuadP(order))()
    top = mesh.z[-1]
    facets = m.facets_satisfying(lambda x: np.abs(x[1] - top) < 1e-9 * (top - mesh.z[0]))
    fb = FacetBasis(m, element, facets=facets, intorder=2 * order + 2)
    if fb.N != n_scalar:
        raise ComputationError("the section's face basis does not number its DOFs as the assembly's")

    @LinearForm
    def first(v, w):
        return v * w.x[0]

    @LinearForm
    def second(v, w):
        return v * w.x[0] ** 2

    return first.assemble(fb), second.assemble(fb)


def _harmonic_solve(sec, n: int, loads: list, f_cut_Hz: float, backend: str, need_all: bool,
                    flexural: bool = False, components: tuple | None = None):
    """Harmonic n on one factorisation: the section solves of ``loads`` (full-DOF vectors) and the eigenpairs
    up to ``f_cut_Hz`` (the last solve's highest at or above it). Returns (omega^2, vectors on all DOFs, the
    solves' x on all DOFs). ``need_all`` False: the lowest pair alone when it already lies above the cut-off;
    ``flexural``: more pairs until one is a flexural mode, wherever it lies; ``components``: only these
    displacement components (0, 1, 2: U, V, W) are unknowns (harmonic 0's families, which do not couple)."""
    from scipy.sparse.linalg import eigsh

    from .solvers import factorize

    keep, T = _reduction(sec, n)
    if components is not None:
        if T is not None:
            raise ValueError("a component family is a selection: harmonic 1's axis constraint couples them")
        keep = keep[np.isin(keep % 3, components)]
    Kf, Mf = sec.stiffness(n), sec.mass()
    if T is None:
        K, M = Kf[keep][:, keep], Mf[keep][:, keep]
    else:
        K, M = (T.T @ Kf @ T).tocsr(), (T.T @ Mf @ T).tocsr()
    N = K.shape[0]

    def full(Y):
        if T is not None:
            return T @ Y
        out = np.zeros((3 * sec.n_scalar, Y.shape[1]))
        out[keep] = Y
        return out

    def restrict(b):
        return T.T @ b if T is not None else b[keep]

    lam_cut = (2 * math.pi * f_cut_Hz) ** 2
    fac = factorize(K, backend)  # clamped: K is positive definite
    try:
        xs = full(np.column_stack([fac.solve(restrict(b)) for b in loads])) if loads else None
        op = fac.as_operator()
        if not need_all:
            lam, X = eigsh(K, M=M, k=1, sigma=0.0, which="LM", OPinv=op, ncv=min(7, N - 1))
            if lam[0] > lam_cut:
                return lam, full(X), xs
        k = min(_START_PAIRS, N - 2)
        while True:
            lam, X = eigsh(K, k=k, M=M, sigma=0.0, which="LM", OPinv=op)
            done = lam.max() >= lam_cut and (not flexural or "flexural" in _kinds(_section_shares(sec, n, full(X))))
            if done:
                break
            if k >= min(_MAX_PAIRS, N - 2):  # the list would end below the cut-off, claimed complete: say so
                what = (f"{_MAX_PAIRS} eigenpairs" if k >= _MAX_PAIRS else f"its {N} unknowns' eigenpairs")
                raise ComputationError(
                    f"harmonic {n}: {what} reach only {math.sqrt(lam.max()) / (2 * math.pi):.6g} Hz, below the "
                    f"{'first flexural mode' if lam.max() >= lam_cut else f'cut-off {f_cut_Hz:.6g} Hz'}: "
                    "lower the cut-off (or use the 3D model)")
            k = min(2 * k, _MAX_PAIRS, N - 2)
    finally:
        fac.free()
    order = np.argsort(lam)
    lam, X = lam[order], X[:, order]
    if not np.all(np.isfinite(lam)) or np.any(lam <= 0):
        raise ComputationError(f"harmonic {n}: non-positive or non-finite eigenvalues {lam[:3]!r} of a clamped body")
    return lam, full(X), xs


def section_interface(spec, f_cutoff_Hz: float, *, min_modes: int = 4, order: int | None = None,
                      size: float | None = None, backend: str = SECTION_BACKEND) -> SectionInterface:
    """The face compliance, the interface modes and every mode up to ``f_cutoff_Hz`` of a magnet spec (free
    top; clamped or glue support), by circumferential harmonics on its section.

    ``f_cutoff_Hz`` <= 0: up to the ``min_modes``-th lowest 3D mode. ``order`` and ``size`` as
    :func:`~femgran.fem.axisymmetric.axisymmetric_modes`.

    Raises
    ------
    ValueError
        For a bead top, another support or a bad order or size.
    ComputationError
        If no flexural mode is found up to the cut-off, or an eigenvalue is not positive.
    """
    t0 = time.perf_counter()
    mesh, p, glue = _section_of(spec, order, size, loaded_top=True)
    R = spec.diameter / 2
    with one_blas_thread():  # as axisymmetric_modes: the section's small dense steps only contend with more
        if not (math.isfinite(f_cutoff_Hz) and f_cutoff_Hz > 0):  # the min_modes-th lowest, on this section
            f_cutoff_Hz = float(_harmonic_modes(spec, max(int(min_modes), 1), mesh, p, glue, backend).frequencies[-1])
        sec = _assemble(mesh, p, spec.material, glue)
        wr, wr2 = _face_loads(mesh, p, sec.n_scalar)
        N3 = 3 * sec.n_scalar
        ndof = int(_reduction(sec, 1)[0].size)
        b_axial, b_twist, b_lateral = np.zeros(N3), np.zeros(N3), np.zeros(N3)
        b_axial[2::3] = 2 * wr / R**2  # mean W: (2 pi / pi R^2) int W r dr
        b_twist[1::3] = 4 * wr2 / R**4  # (2 pi / J) int V r^2 dr
        b_lateral[0::3], b_lateral[1::3] = wr / R**2, -wr / R**2  # (pi / pi R^2) int (U - V) r dr
        M = sec.mass()
        static, static2 = np.zeros(4), np.zeros(4)
        found = []  # (f_Hz, harmonic, kind, polarisation)
        iface = []  # (omega, gains (4,), plane)
        # harmonic 1 first: the list is complete up to f_top = max(cut-off, the first flexural mode), which a
        # stubby magnet has far above the cut-off (the 3D model's first solve reaches it the same way)
        lam, X, xs = _harmonic_solve(sec, 1, [b_lateral], f_cutoff_Hz, backend, need_all=True, flexural=True)
        f = np.sqrt(lam) / (2 * math.pi)
        kinds = _kinds(_section_shares(sec, 1, X))
        try:
            f_top = max(f_cutoff_Hz, next(fj for fj, k in zip(f, kinds) if k == "flexural"))
        except StopIteration:
            raise ComputationError(f"no flexural mode among harmonic 1's {f.size} lowest of the magnet D = "
                                   f"{spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm") from None
        c = math.pi
        x = xs[:, 0]
        static[0] = static[2] = b_lateral @ x / c
        static2[0] = static2[2] = x @ (M @ x) / c
        g_x = (b_lateral @ X) / math.sqrt(c)
        for j in range(f.size):  # the cos family moves u_x, the sin family u_z by the same gain
            iface.append((2 * math.pi * f[j], np.array([g_x[j], 0.0, 0.0, 0.0]), "sagittal"))
            iface.append((2 * math.pi * f[j], np.array([0.0, 0.0, g_x[j], 0.0]), "horizontal"))
        n_results = {1: (f, kinds)}
        n, above = 0, 0
        while True:
            if n != 1:
                c = 2 * math.pi if n == 0 else math.pi
                if n == 0:
                    # the (U, W) family (axial, radial) and the V family (torsion) do not couple at n = 0: solved
                    # apart, a near-degenerate pair of the two cannot come back mixed
                    parts = []
                    for a, b, comps, plane in ((1, b_axial, (0, 2), "sagittal"), (3, b_twist, (1,), "horizontal")):
                        lam_a, X_a, x_a = _harmonic_solve(sec, 0, [b], f_top, backend, need_all=True,
                                                          components=comps)
                        x = x_a[:, 0]
                        static[a], static2[a] = b @ x / c, x @ (M @ x) / c
                        g_a = (b @ X_a) / math.sqrt(c)
                        for j, lj in enumerate(lam_a):
                            g = np.zeros(4)
                            g[a] = g_a[j]
                            iface.append((math.sqrt(lj), g, plane))
                        parts.append((lam_a, X_a))
                    lam = np.concatenate([q[0] for q in parts])
                    X = np.hstack([q[1] for q in parts])
                    rank = np.argsort(lam)  # not ``order``: that is the element order's parameter
                    lam, X = lam[rank], X[:, rank]
                else:
                    lam, X, _ = _harmonic_solve(sec, n, [], f_top, backend, need_all=False)
                f = np.sqrt(lam) / (2 * math.pi)
                kinds = _kinds(_section_shares(sec, n, X))
                n_results[n] = (f, kinds)
            f, kinds = n_results[n]
            for j in np.flatnonzero(f <= f_top):
                pols = ("",) if n == 0 else (("x", "z") if kinds[j] == "flexural" else ("", ""))
                found += [(f[j], n, kinds[j], pol) for pol in pols]
            above = above + 1 if n >= 2 and f[0] > f_top else 0
            if above >= 2:  # two successive harmonics above the list's top: their lowest rises with n from here
                break
            n += 1
            if n > MAX_HARMONIC:
                raise ComputationError(f"the modes up to {f_top:g} Hz are not closed by harmonic {MAX_HARMONIC}")
    found.sort(key=lambda m: m[0])
    iface.sort(key=lambda m: m[0])
    # the interface keeps the modes up to the list's top and, of each average, the first mode above it (as the
    # 3D model's last solve reaches just past its cut-off): the rest is the static residual's, and every
    # retained mode is a coupled cell's DOF
    beyond, kept = set(), []
    for m in iface:
        a = int(np.argmax(np.abs(m[1])))
        if m[0] <= 2 * math.pi * f_top or a not in beyond:
            kept.append(m)
            if m[0] > 2 * math.pi * f_top:
                beyond.add(a)
    iface = kept
    f1 = next(m[0] for m in found if m[2] == "flexural")
    return SectionInterface(
        frequencies=np.array([m[0] for m in found]), harmonics=tuple(m[1] for m in found),
        kinds=tuple(m[2] for m in found), polarisation=tuple(m[3] for m in found), f_flex1_Hz=float(f1),
        static=np.diag(static), static2=np.diag(static2), omega=np.array([m[0] for m in iface]),
        gains=np.array([m[1] for m in iface]).reshape(-1, 4), planes=tuple(m[2] for m in iface),
        ndof=ndof, order=int(p), wall_s=time.perf_counter() - t0)
