"""Modes of a magnet by circumferential harmonics: its meridional section, high-order quads.

A cylinder (with or without its glue layer) is a body of revolution, so its displacement splits
into circumferential harmonics n = 0, 1, 2, ... that do not couple. In harmonic n,

    u_r = U(r, z) cos n theta,   u_theta = V(r, z) sin n theta,   u_z = W(r, z) cos n theta

(for n = 0, u_theta = V(r, z): torsion), and the 3D eigenproblem becomes one 2D eigenproblem per
n on the section [0, R] x [z_0, H], with the strains

    e_rr = U_r,  e_tt = (U + n V) / r,  e_zz = W_z,  g_rz = U_z + W_r,
    g_rt = V_r - (V + n U) / r,  g_tz = V_z - n W / r,

and the energy and mass integrals weighted by r (the factor integral of cos^2 or sin^2 over theta is
common to both and cancels). Each n >= 1 eigenvalue is two 3D modes (the cos and the sin family:
the x- and z-polarised modes of a body along y). The flexural modes are n = 1, torsion and the
axial (and radial) modes n = 0. On the axis the harmonic must be regular: U = V = 0 for n = 0,
W = 0 and U + V = 0 for n = 1, U = V = W = 0 for n >= 2.

The section is meshed with tensor-product Lagrange quads of order p (scikit-fem's
``ElementQuadP``), of about 1.5 min(R, H) side, refined geometrically toward the singular corners --
the clamped edge and, with a glue layer, the glue's edges -- as hp-FEM resolves a corner
singularity: the error then falls geometrically with p (about 7x per order on the three magnets of
``benchmarks/bench_vs_ngsolve.py``). The element matrices are formed vectorised from the scalar
basis (K(n) = K0 + n K1 + n^2 K2 is assembled once for all harmonics).

Frame: the section's z is femgran's magnet axis y (base at 0, top at H, a glue layer below 0).
Only a free top (no bead) and the clamped and glue supports are solved here; anything else needs
the 3D model (:func:`femgran.fem.magnet.magnet_modes`).
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass

import numpy as np

from .._parallel import one_blas_thread
from ..errors import ComputationError
from ..materials import Material, lame_parameters
from .eigencheck import backward_errors

__all__ = ["SectionMesh", "AxisymmetricModes", "section_mesh", "axisymmetric_modes", "harmonic_frequencies",
           "first_flexural_frequency",
           "flexural_error_estimate", "section_dofs", "estimated_section_bytes", "DEFAULT_SECTION_ORDER",
           "FINE_SECTION_ORDER", "MAX_SECTION_ORDER"]

#: Element order p of the section at the default resolution: f1 within 1.9e-5 of NGSolve's p7 reference on
#: the tall, the 4 mm and the 1 mm magnet (docs/validation.md); ``fine`` uses FINE_SECTION_ORDER.
DEFAULT_SECTION_ORDER = 4
FINE_SECTION_ORDER = 6
#: The section's element size over min(R, H): at order 4, 1.5 puts f1 within 1.9e-5 of NGSolve's p7 reference on
#: the three magnets of bench_vs_ngsolve.py in half the time of 1 (2.6e-6 / 1.2e-5 / 8.7e-6 there).
SECTION_SIZE_FACTOR = 1.5
#: Geometric refinement toward each singular corner: levels, and the ratio of successive element sizes
#: (hp-FEM's usual 0.15; 3 levels and 5 agree to 7e-8 at p = 4 on the tall magnet).
CORNER_LEVELS, CORNER_RATIO = 3, 0.15
#: The factorisation of a section's K: SciPy's SuperLU factors and solves these 2D systems (1-5k DOF with dense
#: element blocks) 1.5-3x faster than PARDISO (measured on the tall magnet at p = 4).
SECTION_BACKEND = "superlu"
#: The highest section order a user may ask for (the error estimate solves one order higher).
MAX_SECTION_ORDER = 10
#: The smallest 1 - 2 nu solved: nearer incompressibility the displacement-only section loses the volumetric
#: stiffness to round-off (f1 +2.5e-3 off at 1 - 2 nu = 2e-8, -24 % at 2e-10; 1.6e-4 at 2e-7, as its estimate says).
MIN_COMPRESSIBILITY = 1e-7
#: Bytes per section DOF and stored matrix entry (the CSR data and index of K0, K1, K2, M and one K(n), the LU
#: factor's fill about twice K's): what the size guard prices.
BYTES_PER_SECTION_ENTRY = 100
#: The error estimate's ratio of successive differences beyond which convergence counts as pre-asymptotic,
#: and its floor (see flexural_error_estimate).
RHO_PREASYMPTOTIC, ESTIMATE_FLOOR = 0.9, 1e-9
#: Harmonics tried before giving up finding the lowest modes (they rise about linearly with n).
MAX_HARMONIC = 200


@dataclass(frozen=True)
class SectionMesh:
    """The meridional section's tensor-product grid: r and z break points [m], and the glue rows.

    Attributes
    ----------
    r, z : ndarray
        Grid lines (r from 0 to R; z from the clamped bottom to H).
    glue_below : float
        Rows below this z are glue (-inf without a glue layer).
    """

    r: np.ndarray
    z: np.ndarray
    glue_below: float = -math.inf

    @property
    def n_elements(self) -> int:
        """Number of quads."""
        return (self.r.size - 1) * (self.z.size - 1)

    def summary(self) -> dict:
        """Vertices, quads, their (straight) geometric order, the smallest element side and the largest
        (``size_mm``), for JSON output."""
        return {"nodes": int(self.r.size * self.z.size), "elements": self.n_elements, "order": 1,
                "min_size_mm": float(min(np.diff(self.r).min(), np.diff(self.z).min()) * 1e3),
                "size_mm": float(max(np.diff(self.r).max(), np.diff(self.z).max()) * 1e3)}


def _graded_lines(breaks, size: float, singular, levels: int, ratio: float) -> np.ndarray:
    """Grid lines through ``breaks``, at most ``size`` apart, refined geometrically toward each
    point of ``singular`` (both sides): the element next to it is split at ratio^k of its length."""
    breaks = np.unique(np.asarray(breaks, dtype=float))
    lines = [breaks[:1]]
    for a, b in zip(breaks[:-1], breaks[1:]):
        lines.append(np.linspace(a, b, max(1, math.ceil((b - a) / size - 1e-9)) + 1)[1:])
    x = np.concatenate(lines)
    extra = []
    for s in singular:
        i = int(np.argmin(np.abs(x - s)))
        steps = ratio ** np.arange(1, levels + 1)
        if i > 0:
            extra.append(s - (s - x[i - 1]) * steps)
        if i < x.size - 1:
            extra.append(s + (x[i + 1] - s) * steps)
    return np.unique(np.concatenate([x, *extra])) if extra else x


def section_mesh(diameter: float, height: float, glue_thickness: float = 0.0, *, size: float | None = None,
                 levels: int = CORNER_LEVELS, ratio: float = CORNER_RATIO, loaded_top: bool = False) -> SectionMesh:
    """The section's grid: quads of about ``size`` (default 1.5 min(R, H)), graded toward the singular corners.

    The clamped edge (r = R at the bottom) is singular; with a glue layer of ``glue_thickness`` (below
    z = 0, clamped at its bottom) so is the glue's top edge, where two materials meet a free surface.
    The glue layer is one row of elements, graded toward both its edges. ``loaded_top``: the top face
    carries a uniform traction (the face compliance's loads), whose edge at r = R is singular too: the rows
    are graded toward the top as well (the 4 mm magnet's lateral compliance at order 4: 4e-4 -> 3e-5 off).
    """
    R, H, t = diameter / 2, height, glue_thickness
    for name, v in (("diameter", diameter), ("height", height)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"magnet {name} must be > 0 m, got {v!r}")
    if not (math.isfinite(t) and t >= 0):
        raise ValueError(f"glue thickness must be >= 0 m, got {t!r}")
    h = SECTION_SIZE_FACTOR * min(R, H) if size is None else float(size)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"section element size must be > 0 m, got {size!r}")
    if not (isinstance(levels, int) and levels >= 0 and 0 < ratio < 1):
        raise ValueError(f"corner grading needs levels >= 0 and a ratio in (0, 1), got {levels!r}, {ratio!r}")
    r = _graded_lines([0.0, R], h, [R], levels, ratio)
    top = [H] if loaded_top else []
    if t > 0:
        z = _graded_lines([-t, 0.0, H], h, [-t, 0.0, *top], levels, ratio)
        return SectionMesh(r=r, z=z, glue_below=0.0)
    return SectionMesh(r=r, z=_graded_lines([0.0, H], h, [0.0, *top], levels, ratio))


# ----------------------------------------------------------------------------- assembly


@dataclass(frozen=True, eq=False)
class _Section:
    """A section's assembled harmonic matrices on one CSR pattern: K(n) = K0 + n K1 + n^2 K2, M; the axis
    and base DOFs. Assembled for one harmonic only (``harmonic``), K1 and K2 are None and K0 is K(harmonic)."""

    indptr: np.ndarray
    indices: np.ndarray
    k0: np.ndarray  # CSR data of K0 (or of K(harmonic))
    k1: np.ndarray | None
    k2: np.ndarray | None
    m: np.ndarray  # CSR data of M
    harmonic: int | None
    axis: np.ndarray  # scalar DOFs on r = 0
    base: np.ndarray  # scalar DOFs on the clamped bottom
    n_scalar: int
    # the quadrature data the classification reuses: per element, basis values, r, weights and row index
    phi: np.ndarray  # (nb, nel, nq)
    elem_dofs: np.ndarray  # (nb, nel)
    rq: np.ndarray  # (nel, nq)
    wq: np.ndarray  # (nel, nq): rho r dx
    row: np.ndarray  # (nel,) the element's z row

    def _csr(self, data):
        from scipy import sparse

        N = self.indptr.size - 1
        return sparse.csr_matrix((data, self.indices, self.indptr), shape=(N, N))

    def stiffness(self, n: int):
        """K(n) (CSR)."""
        if self.harmonic is not None:
            if n != self.harmonic:
                raise ValueError(f"this section was assembled for harmonic {self.harmonic} only, not {n}")
            return self._csr(self.k0)
        return self._csr(self.k0 + n * self.k1 + n * n * self.k2)

    def mass(self):
        """M (CSR)."""
        return self._csr(self.m)


def _isotropic_D(mat: Material) -> np.ndarray:
    """The 6x6 matrix of the energy in (e_rr, e_tt, e_zz, g_rz, g_rt, g_tz) (engineering shears)."""
    lam, mu = lame_parameters(mat.E, mat.nu)
    D = np.zeros((6, 6))
    D[:3, :3] = lam
    D[[0, 1, 2], [0, 1, 2]] += 2 * mu
    D[[3, 4, 5], [3, 4, 5]] = mu
    return D


def _assemble(mesh: SectionMesh, order: int, magnet: Material, glue: Material | None,
              harmonic: int | None = None) -> _Section:
    """K0, K1, K2 and M of the section (or, with ``harmonic``, K of that harmonic and M: one product, not three)."""
    from skfem import Basis, ElementQuad1, ElementQuad2, ElementQuadP, MeshQuad

    m = MeshQuad.init_tensor(mesh.r, mesh.z)
    element = {1: ElementQuad1, 2: ElementQuad2}.get(order, lambda: ElementQuadP(order))()  # the same spaces
    # p + 1 Gauss points per direction integrate the polynomial terms exactly (the r-weighted mass has degree
    # 2p + 1 in r), and on the axis' elements, where the regularity conditions make every strain a polynomial,
    # the 1/r terms too; off the axis those are rational: p + 2 points change the frequencies by 3e-10
    # (measured on the three magnets and the glue layer, harmonics 0-2)
    sb = Basis(m, element, intorder=2 * order)
    nb, nel = sb.element_dofs.shape
    phi = np.stack([np.asarray(sb.basis[i][0]) for i in range(nb)])  # (nb, nel, nq)
    grad = np.stack([sb.basis[i][0].grad for i in range(nb)])  # (nb, 2, nel, nq)
    x = np.asarray(sb.global_coordinates())  # (2, nel, nq)
    r, dx = x[0], sb.dx
    if np.any(r <= 0):
        raise ComputationError("a quadrature point lies on the axis: the section's 1/r terms are undefined there")
    zc = m.p[1, m.t].mean(axis=0)
    in_glue = zc < mesh.glue_below
    mats = [glue if g else magnet for g in in_glue]
    Ds = np.stack([_isotropic_D(mt) for mt in mats])  # (nel, 6, 6)
    rho = np.array([mt.rho for mt in mats])
    dr, dz = grad[:, 0], grad[:, 1]
    inv_r = 1.0 / r
    nq = r.shape[1]
    # B0, B1: strains of each vector basis function (3 nb, U V W interleaved), n-free and n-coefficient parts
    B0 = np.zeros((nel, nq, 6, 3 * nb))
    B1 = np.zeros((nel, nq, 6, 3 * nb))
    t = lambda a: np.moveaxis(a, 0, -1)  # noqa: E731 (nb, nel, nq) -> (nel, nq, nb)
    U, V, W = slice(0, None, 3), slice(1, None, 3), slice(2, None, 3)
    B0[:, :, 0, U] = t(dr)
    B0[:, :, 1, U] = t(phi * inv_r)
    B0[:, :, 2, W] = t(dz)
    B0[:, :, 3, U] = t(dz)
    B0[:, :, 3, W] = t(dr)
    B0[:, :, 4, V] = t(dr - phi * inv_r)
    B0[:, :, 5, V] = t(dz)
    B1[:, :, 1, V] = t(phi * inv_r)
    B1[:, :, 4, U] = t(-phi * inv_r)
    B1[:, :, 5, W] = t(-phi * inv_r)
    w = r * dx  # (nel, nq)
    # B^T (w D B) per element as batched matrix products (einsum's loops were 10x slower)
    DB0 = (Ds[:, None] @ B0 * w[:, :, None, None]).reshape(nel, nq * 6, 3 * nb)
    DB1 = (Ds[:, None] @ B1 * w[:, :, None, None]).reshape(nel, nq * 6, 3 * nb)
    if harmonic is not None:
        B0 = B0 + harmonic * B1
        DB0 = DB0 + harmonic * DB1
    B0t = np.swapaxes(B0.reshape(nel, nq * 6, 3 * nb), 1, 2)
    k0 = B0t @ DB0
    if harmonic is None:
        k1 = B0t @ DB1
        k1 = k1 + np.swapaxes(k1, 1, 2)
        k2 = np.swapaxes(B1.reshape(nel, nq * 6, 3 * nb), 1, 2) @ DB1
    ms = np.einsum("ieq,jeq,eq->eij", phi, phi, w * rho[:, None])  # scalar mass (nel, nb, nb)
    me = np.zeros((nel, 3 * nb, 3 * nb))
    for c in range(3):
        me[:, c::3, c::3] = ms
    gd = (3 * sb.element_dofs.T[:, :, None] + np.arange(3)[None, None, :]).reshape(nel, 3 * nb)  # (nel, 3nb)
    rows = np.repeat(gd, 3 * nb, axis=1).ravel()
    cols = np.tile(gd, (1, 3 * nb)).ravel()
    N = 3 * sb.N
    # one CSR pattern for every matrix: the harmonics' K(n) are then sums of data arrays
    entry, which = np.unique(rows.astype(np.int64) * N + cols, return_inverse=True)
    entry_rows, indices = np.divmod(entry, N)
    indptr = np.searchsorted(entry_rows, np.arange(N + 1))

    def summed(ke):
        return np.bincount(which, weights=ke.ravel(), minlength=entry.size)

    scalar = Basis(m, element, intorder=1)
    axis = scalar.get_dofs(lambda p: p[0] < 1e-6 * mesh.r[1]).all()
    zb = mesh.z[0]
    # the bottom line's DOFs lie on it exactly; the next grid line may be very close (a graded 1 um glue layer)
    base = scalar.get_dofs(lambda p: np.abs(p[1] - zb) < 1e-6 * (mesh.z[1] - zb)).all()
    row = np.searchsorted(mesh.z, zc) - 1
    one = harmonic is None
    return _Section(indptr=indptr, indices=indices.astype(np.int32), k0=summed(k0),
                    k1=summed(k1) if one else None, k2=summed(k2) if one else None, m=summed(me),
                    harmonic=harmonic, axis=axis, base=base, n_scalar=sb.N, phi=phi, elem_dofs=sb.element_dofs, rq=r, wq=w * rho[:, None], row=row)


def _reduction(sec: _Section, n: int):
    """The free DOFs of harmonic n (clamped base, the axis' regularity) and, for n = 1, the map T from
    them to all DOFs (U + V = 0 on the axis: V follows U); None for the other harmonics (a selection)."""
    from scipy import sparse

    N = 3 * sec.n_scalar
    fixed = np.zeros(N, dtype=bool)
    for c in range(3):
        fixed[3 * sec.base + c] = True
    ax = sec.axis
    comps = {0: (0, 1), 1: (2,)}.get(n, (0, 1, 2))
    for c in comps:
        fixed[3 * ax + c] = True
    slave = np.zeros(N, dtype=bool)
    master = np.array([], dtype=int)
    if n == 1:  # U + V = 0 on the axis: V follows U
        master = 3 * ax[~fixed[3 * ax]]
        slave[master + 1] = True
    keep = np.flatnonzero(~fixed & ~slave)
    if n != 1:
        return keep, None
    col = -np.ones(N, dtype=int)
    col[keep] = np.arange(keep.size)
    rows = np.concatenate([keep, master + 1])
    cols = np.concatenate([col[keep], col[master]])
    vals = np.concatenate([np.ones(keep.size), -np.ones(master.size)])
    return keep, sparse.csr_matrix((vals, (rows, cols)), shape=(N, keep.size))


def _solve_harmonic(sec: _Section, n: int, k: int, backend: str = SECTION_BACKEND, above: float = math.inf):
    """The k lowest eigenpairs of harmonic n: (omega^2 ascending, vectors on all DOFs, backward errors, DOF,
    M-orthogonality error). With ``above`` [rad^2/s^2], the lowest pair alone when it lies above that (a
    cheap first solve: 6-12 solves against 20-45 for k pairs)."""
    from scipy.sparse.linalg import eigsh

    from .solvers import factorize

    keep, T = _reduction(sec, n)
    Kf, Mf = sec.stiffness(n), sec.mass()
    if T is None:
        K, M = Kf[keep][:, keep], Mf[keep][:, keep]
    else:
        K, M = (T.T @ Kf @ T).tocsr(), (T.T @ Mf @ T).tocsr()
    k = min(k, K.shape[0] - 2)
    if k < 1:
        raise ComputationError(f"harmonic {n} has {K.shape[0]} free DOF: too few to solve")
    fac = factorize(K, backend)  # clamped: K is positive definite, shift 0
    try:
        op = fac.as_operator()
        # one pair: a 7-vector Lanczos space (6-12 solves, against 21-31 for ARPACK's default 20)
        one_pair = {"k": 1, "ncv": min(7, K.shape[0] - 1)}
        lam = None
        if math.isfinite(above) or k == 1:
            lam, X = eigsh(K, M=M, sigma=0.0, which="LM", OPinv=op, **one_pair)
            if k > 1 and lam[0] <= above:
                lam = None
        if lam is None:
            lam, X = eigsh(K, k=k, M=M, sigma=0.0, which="LM", OPinv=op)
    finally:
        fac.free()
    order = np.argsort(lam)
    lam, X = lam[order], X[:, order]
    if not np.all(np.isfinite(lam)) or np.any(lam <= 0):
        raise ComputationError(f"harmonic {n}: non-positive or non-finite eigenvalues {lam[:3]!r} of a clamped body")
    eta = backward_errors(K, M, X, lam)
    ortho = float(np.abs(X.T @ (M @ X) - np.eye(X.shape[1])).max())
    if T is None:
        full = np.zeros((3 * sec.n_scalar, X.shape[1]))
        full[keep] = X
    else:
        full = T @ X
    return lam, full, eta, K.shape[0], ortho


# ----------------------------------------------------------------------------- classification


def _section_shares(sec: _Section, n: int, X: np.ndarray) -> np.ndarray:
    """Per mode, the kinetic-energy shares of the beam-like section motions (as the 3D classifier's
    slice fits, :func:`femgran.fem.classify.classify_modes`): columns bending, torsion, axial.

    Each element row of the section is a slice; in it the mode is fitted, mass-weighted, by
    n = 1: translation + rotation of the section, (U, V, W) = (a, -a, phi r); n = 0: rotation about
    the axis, V = omega r, and axial translation, W = c. Other harmonics have no beam-like motion.
    """
    out = np.zeros((X.shape[1], 3))
    if n > 1:
        return out
    ed = sec.elem_dofs  # (nb, nel)
    fields = [np.einsum("ieq,iem->eqm", sec.phi, X[3 * ed + c]) for c in range(3)]  # (nel, nq, m)
    w, r = sec.wq, sec.rq
    total = sum(np.einsum("eq,eqm->m", w, f * f) for f in fields)
    one, zero = np.ones_like(r), np.zeros_like(r)
    if n == 1:
        families = {0: [(one, -one, zero), (zero, zero, r)]}
    else:
        families = {1: [(zero, r, zero)], 2: [(zero, zero, one)]}
    for col, fam in families.items():
        cap = np.zeros(X.shape[1])
        for s in np.unique(sec.row):
            e = sec.row == s
            B = [np.stack(b)[:, e] for b in fam]  # each (3, ne, nq)
            A = np.array([[np.sum(w[e] * np.sum(bi * bj, axis=0)) for bj in B] for bi in B])
            rhs = np.array([sum(np.einsum("eq,eqm->m", w[e] * bi[c], fields[c][e]) for c in range(3)) for bi in B])
            cap += np.einsum("im,im->m", rhs, np.linalg.solve(A, rhs))
        out[:, col] = cap / np.maximum(total, 1e-300)
    return out


def _kinds(shares: np.ndarray) -> list[str]:
    kinds = []
    for s in shares:
        best = max((s[0], "flexural"), (s[1], "torsional"), (s[2], "axial"))
        kinds.append(best[1] if best[0] >= 0.5 else "other")
    return kinds


# ----------------------------------------------------------------------------- modes


@dataclass(frozen=True, eq=False)
class AxisymmetricModes:
    """The lowest modes of a body of revolution, in 3D order (each n >= 1 harmonic mode twice).

    Attributes
    ----------
    frequencies : ndarray, shape (n,)
        [Hz], ascending.
    harmonics : tuple of int
        The circumferential harmonic of each mode.
    ranks : tuple of int
        Each mode's place among its harmonic's eigenvalues (0: the harmonic's lowest).
    kinds : tuple of str
        ``flexural`` / ``torsional`` / ``axial`` / ``other`` (the beam classification's labels).
    polarisation : tuple of str or None
        ``"x"`` (the cos family) / ``"z"`` (the sin family) for flexural modes, else None.
    fractions : ndarray, shape (n, 3)
        Kinetic-energy shares of bending, torsion and axial section motions.
    residuals : ndarray, shape (n,)
        Normwise backward errors of each harmonic eigenpair (:func:`~femgran.fem.eigencheck.backward_errors`).
    ndof : dict
        Free DOF of each harmonic solved.
    orthogonality_error : float
        max |X^T M X - I| over the harmonics' eigenvectors.
    order : int
        The section's element order p.
    mesh : SectionMesh
    timings_s : dict
        ``assemble`` and ``solve`` wall times [s].
    """

    frequencies: np.ndarray
    harmonics: tuple
    ranks: tuple
    kinds: tuple
    polarisation: tuple
    fractions: np.ndarray
    residuals: np.ndarray
    ndof: dict
    order: int
    mesh: SectionMesh
    orthogonality_error: float
    timings_s: dict

    def first_flexural_rank(self) -> int:
        """The first flexural mode's place among its harmonic's eigenvalues (0: harmonic 1's lowest)."""
        for k, r in zip(self.kinds, self.ranks):
            if k == "flexural":
                return int(r)
        raise ComputationError(f"no flexural mode among the {self.frequencies.size} computed")

    def first_flexural_Hz(self) -> float:
        """The lowest flexural frequency [Hz] (ComputationError if none was computed)."""
        for f, k in zip(self.frequencies, self.kinds):
            if k == "flexural":
                return float(f)
        raise ComputationError(f"no flexural mode among the {self.frequencies.size} computed")

    def records(self) -> list[dict]:
        """One dict per mode (``f_Hz``, ``kind``, ``polarisation``, ``residual``, ``harmonic``), for JSON."""
        return [{"f_Hz": float(f), "kind": k, "polarisation": p, "residual": float(r), "harmonic": int(h)}
                for f, k, p, r, h in zip(self.frequencies, self.kinds, self.polarisation, self.residuals,
                                         self.harmonics)]


def _check_spec(spec) -> None:
    if spec.top != "free":
        raise ValueError(f"the axisymmetric method solves a free top; top {spec.top!r} (a bead) needs the 3D model")
    if spec.support not in ("clamped", "glue"):
        raise ValueError(f"support must be 'clamped' or 'glue', got {spec.support!r}")
    for name, mat in spec.materials().items():
        if 1 - 2 * mat.nu < MIN_COMPRESSIBILITY:
            raise ValueError(f"the {name}'s Poisson's ratio {mat.nu!r} is within {MIN_COMPRESSIBILITY / 2:g} of 0.5: "
                             "the axisymmetric section (displacements only) loses its volumetric stiffness to "
                             "round-off there; the 3D method's P2-P0 elements solve it (--method 3d)")


def section_dofs(spec, order: int | None = None, size: float | None = None, *, estimate: bool = False) -> int:
    """The DOF count (all three components, before the supports) of a spec's section, without assembling it
    (``estimate``: orders up to the error estimate's MAX_SECTION_ORDER + 1 allowed)."""
    mesh, p, _ = _section_of(spec, order, size, estimate=estimate)
    return 3 * (p * (mesh.r.size - 1) + 1) * (p * (mesh.z.size - 1) + 1)


def estimated_section_bytes(spec, order: int | None = None, size: float | None = None, *,
                            estimate: bool = False) -> float:
    """Peak memory [bytes] of a section solve at ``order`` on a spec, estimated before assembling."""
    p = _section_of(spec, order, size, estimate=estimate)[1]
    return section_dofs(spec, p, size, estimate=estimate) * 3 * (2 * p + 1) ** 2 * BYTES_PER_SECTION_ENTRY


def _section_of(spec, order: int | None, size: float | None, estimate: bool = False, loaded_top: bool = False):
    """(section mesh, order, glue material or None) of a spec; ``estimate``: the error estimate's p + 1 allowed;
    ``loaded_top``: see :func:`section_mesh`."""
    _check_spec(spec)
    p = order if order is not None else (FINE_SECTION_ORDER if spec.resolution == "fine" else DEFAULT_SECTION_ORDER)
    top = MAX_SECTION_ORDER + (1 if estimate else 0)
    if isinstance(p, bool) or not (isinstance(p, numbers.Integral) and 1 <= p <= top):
        raise ValueError(f"section element order must be an integer in [1, {MAX_SECTION_ORDER}], got {p!r}")
    tg = spec.glue_thickness if spec.support == "glue" else 0.0
    mesh = section_mesh(spec.diameter, spec.height, tg, size=size, loaded_top=loaded_top)
    return mesh, p, (spec.glue if tg > 0 else None)


def harmonic_frequencies(spec, n: int, k: int, *, order: int | None = None, size: float | None = None,
                         backend: str = SECTION_BACKEND, _estimate: bool = False) -> np.ndarray:
    """The k lowest frequencies [Hz] of harmonic n of a magnet spec (free top; clamped or glue support)."""
    mesh, p, glue = _section_of(spec, order, size, estimate=_estimate)
    p = int(p)
    with one_blas_thread():  # see axisymmetric_modes
        sec = _assemble(mesh, p, spec.material, glue, harmonic=n)
        lam = _solve_harmonic(sec, n, k, backend)[0]
    return np.sqrt(lam) / (2 * math.pi)


def first_flexural_frequency(spec, *, order: int | None = None, size: float | None = None,
                             backend: str = SECTION_BACKEND) -> float:
    """The lowest flexural frequency [Hz] of a magnet spec: harmonic 1's lowest mode labelled flexural (its
    three lowest pairs solved; ComputationError if none of them is). What ``calibrate --method axisymmetric``
    solves at each height."""
    mesh, p, glue = _section_of(spec, order, size)
    with one_blas_thread():
        sec = _assemble(mesh, p, spec.material, glue, harmonic=1)
        lam, X = _solve_harmonic(sec, 1, 3, backend)[:2]
        kinds = _kinds(_section_shares(sec, 1, X))
    for w2, kind in zip(lam, kinds):
        if kind == "flexural":
            return float(np.sqrt(w2) / (2 * math.pi))
    raise ComputationError(f"no flexural mode among harmonic 1's three lowest of the magnet D = "
                           f"{spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm")


def axisymmetric_modes(spec, n_modes: int = 10, *, order: int | None = None, size: float | None = None,
                       backend: str = SECTION_BACKEND) -> AxisymmetricModes:
    """The ``n_modes`` lowest 3D modes of a magnet (:class:`~femgran.fem.magnet.MagnetSpec`, free top),
    from its circumferential harmonics.

    Harmonics n = 0, 1, 2, ... are solved for up to ``n_modes`` eigenpairs each until two successive
    harmonics start above the ``n_modes``-th lowest frequency found (a harmonic's lowest frequency
    rises with n once n is past the first few). ``order`` is the section's element order p (default
    :data:`DEFAULT_SECTION_ORDER`, :data:`FINE_SECTION_ORDER` at ``resolution="fine"``), ``size`` its
    element size [m] (default 1.5 min(R, H)), ``backend`` the factorisation (:func:`~femgran.fem.solvers.factorize`).

    Raises
    ------
    ValueError
        For a bead top or a bad order or size.
    ComputationError
        If no harmonic up to MAX_HARMONIC closes the list, or an eigenvalue is not positive.
    """
    if not (isinstance(n_modes, int) and n_modes >= 1):
        raise ValueError(f"number of modes must be an integer >= 1, got {n_modes!r}")
    mesh, p, glue = _section_of(spec, order, size)
    # one BLAS thread: the batched element products and ARPACK's small dense steps only contend with more
    # (two threads made the 4 mm magnet's assembly 15x slower on this 2-core machine under load)
    with one_blas_thread():
        return _harmonic_modes(spec, n_modes, mesh, p, glue, backend)


def _harmonic_modes(spec, n_modes, mesh, p, glue, backend) -> AxisymmetricModes:
    """:func:`axisymmetric_modes` on a checked section."""
    t0 = time.perf_counter()
    sec = _assemble(mesh, p, spec.material, glue)
    t1 = time.perf_counter()
    found = []  # (f, harmonic, kind, polarisation, shares, residual, rank in its harmonic)
    ndof, above, ortho, cutoff = {}, 0, 0.0, math.inf  # cutoff: the n_modes-th lowest frequency found so far
    for n in range(MAX_HARMONIC + 1):
        # every n >= 1 eigenvalue is two 3D modes: half as many pairs close the list
        lam, X, eta, nd, o = _solve_harmonic(sec, n, n_modes if n == 0 else math.ceil(n_modes / 2), backend,
                                             above=(2 * math.pi * cutoff) ** 2)
        ndof[n], ortho = nd, max(ortho, o)
        f = np.sqrt(lam) / (2 * math.pi)
        shares = _section_shares(sec, n, X)
        for j, kind in enumerate(_kinds(shares)):
            pols = (None,) if n == 0 else (("x", "z") if kind == "flexural" else (None, None))
            for pol in pols:
                found.append((f[j], n, kind, pol, shares[j], eta[j], j))
        found.sort(key=lambda m: m[0])
        cutoff = found[n_modes - 1][0] if len(found) >= n_modes else math.inf
        above = above + 1 if n >= 1 and f[0] > cutoff else 0
        if above >= 2:
            break
    else:
        raise ComputationError(f"the {n_modes} lowest modes are not closed by harmonic {MAX_HARMONIC}")
    t2 = time.perf_counter()
    keep = found[:n_modes]
    return AxisymmetricModes(
        frequencies=np.array([m[0] for m in keep]), harmonics=tuple(m[1] for m in keep),
        ranks=tuple(m[6] for m in keep),
        kinds=tuple(m[2] for m in keep), polarisation=tuple(m[3] for m in keep),
        fractions=np.array([m[4] for m in keep]), residuals=np.array([m[5] for m in keep]), ndof=ndof, order=p,
        mesh=mesh, orthogonality_error=ortho, timings_s={"assemble": t1 - t0, "solve": t2 - t1})


def flexural_error_estimate(spec, modes: AxisymmetricModes, *, size: float | None = None,
                            backend: str = SECTION_BACKEND) -> float:
    """Relative error estimate of the first flexural frequency of ``modes`` (at its order p), from the same
    harmonic-1 mode at orders p - 1 and p + 1 (on the same section: ``size`` as the solve's).

    The spaces are nested in p, so the frequency falls monotonically toward the limit, the differences
    d_q = f_{q-1} - f_q shrinking about geometrically (by rho = d_{p+1} / d_p per order). The error
    left at p is then d_{p+1} + d_{p+2} + ... = d_{p+1} / (1 - rho): the higher order is solved
    because Aitken's extrapolation from p - 2, p - 1, p alone fell 3-5x below the error on a glue
    layer, whose first differences are not yet geometric. Where they do not shrink (rho >= 0.9, or
    d_p <= 0: pre-asymptotic) rho is taken as 0.9, a conservative 10 d_{p+1}; at order 1, which has no
    lower order, as 1/2. The result is at least :data:`ESTIMATE_FLOOR` (the 1/r quadrature makes the
    spaces nested only to about 3e-10).

    Measured against NGSolve's p7 reference at the default order 4: estimate / error 0.99 (tall),
    0.90 (4 mm), 0.95 (1 mm disc) (docs/validation.md).
    """
    order = modes.order
    j = modes.first_flexural_rank()
    f1_Hz = modes.first_flexural_Hz()

    def at(q):
        return harmonic_frequencies(spec, 1, j + 1, order=q, size=size, backend=backend, _estimate=True)[j]

    higher = at(order + 1)
    d_next = f1_Hz - higher
    if order == 1:
        rho = 0.5
    else:
        d_p = at(order - 1) - f1_Hz
        rho = d_next / d_p if d_p > 0 else math.inf
        rho = rho if 0 <= rho < RHO_PREASYMPTOTIC else RHO_PREASYMPTOTIC
    return max(abs(d_next) / (1 - rho) / f1_Hz, ESTIMATE_FLOOR)
