"""Elastic eigenmodes: shift-invert Lanczos, checked pairs, mode classification.

The shift is negative, sigma = -(omega_est / 2)^2, with omega_est the lowest
elastic frequency of the body itself, estimated by a few block inverse-iteration
steps on K + |sigma0| M (:func:`estimate_shift`; sigma0 = -1e-10 ||K||/||M||, whose
factorisation is reused when it is already that close to zero): K - sigma M is
positive definite, so a Cholesky-type factorisation applies, and free bodies (six
zero modes) need no special case. (:func:`estimate_lowest_frequency`, a beam
formula for the bounding cylinder, is kept for callers that want a cheap guess.)

Every returned pair is checked by its normwise backward error (:func:`backward_errors`),
which is independent of units and scaling and judges rigid modes against the
stiffness scale.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse.linalg as sla

from ..errors import ComputationError
from ..limits import MAX_MAGNET_MODES
from .elasticity import ElasticModel
from .solvers import factorize

__all__ = ["Modes", "solve_modes", "solve_modes_up_to", "estimate_lowest_frequency", "estimate_shift",
           "backward_errors", "stiffness_scale", "body_shape", "BodyShape", "classify_modes", "KINDS", "CLASSIFY",
           "BACKWARD_ERROR_MAX"]

#: Mode kinds returned by the classifiers.
KINDS = ("flexural", "torsional", "axial", "other", "rigid", "in-plane", "out-of-plane", "spheroidal")


@dataclass(frozen=True, eq=False)
class Modes:
    """Eigenpairs of an elastic body, sorted by frequency.

    Attributes
    ----------
    frequencies : ndarray, shape (n,)
        Natural frequencies [Hz].
    shapes : ndarray, shape (ndof_full, n)
        Mode shapes on all DOFs (zero on fixed ones), mass-normalised: Phi^T M Phi = I.
    kinds : tuple of str
        Beam classification: ``flexural``, ``torsional``, ``axial``, ``other``; energy
        classification: ``in-plane`` / ``out-of-plane`` (plate), ``spheroidal`` /
        ``torsional`` (sphere), ``other``; ``rigid`` for rigid-body modes in every case.
    polarisation : tuple of str or None
        The bending direction (``"x"`` / ``"z"`` for a body along y) of flexural modes, else None.
    fractions : ndarray, shape (n, 4)
        Beam classification: share of each mode's kinetic energy captured by beam-like section
        motions: bending in the first transverse axis (x for a body along y), bending in the
        second (z), torsion, axial (see :func:`classify_modes`). Energy classification: shares
        in u_x, u_y, u_z and the normal (plate) / radial (sphere) share (see
        :func:`body_shape`). Zero without classification.
    residuals : ndarray, shape (n,)
        Normwise backward errors of the computed eigenpairs (:func:`backward_errors`);
        rotating degenerate flexural pairs to x/z does not enter them.
    rotation_residuals : ndarray or None
        The same measure for the returned (rotated) vectors, with lambda their Rayleigh
        quotient: the frequency splitting of a rotated near-degenerate pair shows here.
    orthogonality_error : float
        max |Phi^T M Phi - I|.
    sigma : float
        Shift used [rad^2/s^2].
    backend : str
        Factorisation backend.
    timings_s : dict
        ``factorize`` and ``lanczos`` wall times.
    unrotated : Modes or None
        The exact eigenpairs of the same solve before degenerate flexural pairs were
        rotated to x/z (None if nothing was rotated): what a modal expansion such as
        the dynamic compliance should sum over, as a rotated pair carries its tiny
        frequency splitting as error.
    classification : str
        ``"beam"``, ``"plate"``, ``"sphere"``, ``"solid"``/``"energy"`` or ``"none"``: how kinds were given.
    axis : str or None
        The beam axis (``"y"`` for the magnets) or the plate normal; None otherwise.
    """

    frequencies: np.ndarray
    shapes: np.ndarray
    kinds: tuple
    polarisation: tuple
    fractions: np.ndarray
    residuals: np.ndarray
    orthogonality_error: float
    sigma: float
    backend: str
    timings_s: dict
    unrotated: "Modes | None" = None
    rotation_residuals: np.ndarray | None = None
    classification: str = "beam"
    axis: str | None = "y"

    def first(self, kind: str, polarisation: str | None = None) -> int:
        """Index of the lowest mode of a kind (and polarisation); ValueError if none."""
        for i, (k, p) in enumerate(zip(self.kinds, self.polarisation)):
            if k == kind and (polarisation is None or p == polarisation):
                return i
        raise ValueError(f"no {kind} mode among the {self.frequencies.size} computed")

    def first_flexural_Hz(self) -> float:
        """The first flexural frequency [Hz]: the lowest mode classified ``flexural``.

        The one definition femgran uses (study, tables, CLI, calibration).

        Raises
        ------
        ComputationError
            If no computed mode is flexural (too few modes for this body).
        """
        try:
            return float(self.frequencies[self.first("flexural")])
        except ValueError:
            raise ComputationError(f"no flexural mode among the {self.frequencies.size} computed") from None

    def records(self) -> list[dict]:
        """One dict per mode (``f_Hz``, ``kind``, ``polarisation``, ``residual``), for JSON."""
        return [{"f_Hz": float(f), "kind": k, "polarisation": p, "residual": float(r)}
                for f, k, p, r in zip(self.frequencies, self.kinds, self.polarisation, self.residuals)]


def estimate_lowest_frequency(model: ElasticModel) -> float:
    """A physical estimate [Hz] of the lowest (elastic) natural frequency.

    The body is seen as a cylinder along y with the bounding box's length L and
    equivalent radius; the estimate is the lowest of cantilever bending
    (Euler–Bernoulli with a shear-beam correction), torsion c_T/(4L) and axial
    c_L/(4L) -- for a free body the free–free bending value. It only sets the
    shift, so a factor of a few off costs iterations, not accuracy.
    """
    p = model.mesh.points
    ext = p.max(axis=0) - p.min(axis=0)
    L = max(ext[1], 1e-300)
    R = 0.25 * (ext[0] + ext[2])
    mat = min(model.materials.values(), key=lambda m: m.E / m.rho)
    c_T = math.sqrt(mat.shear_modulus / mat.rho)
    c_L = math.sqrt(mat.E / mat.rho)
    clamped = model.fixed.size > 0
    beta = 1.8751 if clamped else 4.7300
    f_bend = beta**2 / (2 * math.pi) * c_L * (R / 2) / L**2
    f_shear = c_T / (4 * L) if clamped else c_T / (2 * L)
    f_b = 1.0 / math.sqrt(1 / f_bend**2 + 1 / f_shear**2)
    f_tor = c_T / (4 * L) if clamped else c_T / (2 * L)
    f_ax = c_L / (4 * L) if clamped else c_L / (2 * L)
    f_section = c_T / (4 * R)  # for flat discs the lowest modes are in-plane / plate-like
    f = min(f_b, f_tor, f_ax, f_section)
    att = model.attachment
    if att is not None and att.body.mass > 0:
        f = min(f, _attached_body_estimate(model, att, L, R, mat))
    return f


def _attached_body_estimate(model, att, L, R, mat) -> float:
    """Lowest frequency [Hz] of a cantilever with the attached body at its tip (Dunkerley bound).

    Translation: k = (L^3 / 3EI + L / (kappa G A))^-1 against m + 0.24 m_beam; rocking: EI / L
    against the body's inertia about the tip. Only a shift estimate (a lower bound, roughly).
    """
    A, I_ = math.pi * R**2, math.pi * R**4 / 4
    k = 1.0 / (L**3 / (3 * mat.E * I_) + L / (0.85 * mat.shear_modulus * A))
    m_beam = mat.rho * A * L
    w_t2 = k / (att.body.mass + 0.24 * m_beam)
    J = att.body.inertia_about(att.reference)[2, 2]
    w_r2 = mat.E * I_ / L / J if J > 0 else math.inf
    return math.sqrt(1.0 / (1.0 / w_t2 + 1.0 / w_r2)) / (2 * math.pi)


#: Backward error above which a computed eigenpair is refused (see :func:`backward_errors`).
BACKWARD_ERROR_MAX = 1e-8
#: |lambda| below this fraction of the stiffness scale ||K||_1 / ||M||_1 is a rigid-body mode.
RIGID_RTOL = 1e-12
#: Classification choices of :func:`solve_modes` (True = "beam", False = "none").
CLASSIFY = ("auto", "beam", "none")


def stiffness_scale(K, M) -> float:
    """||K||_1 / ||M||_1 [rad^2/s^2]: the order of the largest eigenvalue of the discrete body."""
    return _norm1(K) / max(_norm1(M), 1e-300)


def _norm1(A) -> float:
    """1-norm (largest absolute column sum) of a sparse matrix."""
    return float(abs(A).sum(axis=0).max())


def backward_errors(K, M, X, lam) -> np.ndarray:
    """Normwise backward error of each pair (lam_j, x_j) of K x = lam M x (1-norms).

    eta_j = ||K x - lam M x||_1 / (||K||_1 ||x||_1 + |lam| ||M||_1 ||x||_1): the smallest
    relative perturbation of K and M of which the pair is exact (Higham & Higham 1998).
    It does not depend on the units or on how K and M are scaled, and judges a rigid
    mode (lam ~ 0) against the stiffness scale ||K||: a computed pair is as good as
    double precision allows when eta is a modest multiple of 1e-16.
    """
    X = np.asarray(X)
    if X.ndim == 1:
        X = X[:, None]
    lam = np.atleast_1d(lam)
    nK, nM = _norm1(K), _norm1(M)
    R = K @ X - (M @ X) * lam[None, :]
    xn = np.abs(X).sum(axis=0)
    return np.abs(R).sum(axis=0) / np.maximum((nK + np.abs(lam) * nM) * xn, 1e-300)


#: The first shift of :func:`estimate_shift`, as a fraction of the stiffness scale: below the lowest
#: elastic eigenvalue of any body meshed with a sane number of elements (a 10 m x 5 cm free plate,
#: NAFEMS FV12: lambda_1 ~ 2e-11 ||K||/||M||; the magnets ~ 1e-5), so inverse iteration separates the
#: low modes; K + |sigma0| M stays definite (condition ~1e10 on a free body's rigid modes).
SHIFT0_RTOL = 1e-10


def estimate_shift(K, M, *, backend: str = "auto", block: int = 12, steps: int = 5, rng_seed: int = 0):
    """A negative shift from the body itself: a few block inverse-iteration steps.

    K - sigma0 M with sigma0 = -:data:`SHIFT0_RTOL` ||K||_1/||M||_1 (definite for a free body) is
    factorised; ``steps`` steps of subspace iteration on
    ``block`` vectors with Rayleigh-Ritz give the lowest eigenvalues to a few digits, and
    the shift is sigma = -lambda_e / 4 (i.e. -(omega_e / 2)^2) with lambda_e the lowest
    non-rigid Ritz value. When the body has no rigid modes and sigma0 is already as close to
    zero as that (|sigma0| <= 2 |sigma|), its factorisation is kept for the Lanczos solve: then
    no second factorisation is paid.

    Returns
    -------
    sigma : float
    F : Factorization or None
        The factorisation of K - sigma M when it can be reused (the caller frees it), else None.
    info : dict
        ``sigma0``, ``lambda_e`` (the estimate) and ``ritz`` (the Ritz values).
    """
    n = K.shape[0]
    scale = stiffness_scale(K, M)
    sigma0 = -SHIFT0_RTOL * scale
    F = factorize((K - sigma0 * M).tocsr(), backend)
    b = int(min(block, max(n - 2, 1)))
    X = np.random.default_rng(rng_seed).standard_normal((n, b))
    theta = np.zeros(b)
    for _ in range(steps):
        X = F.solve(M @ X)
        X = np.asarray(X).reshape(n, b)
        # Rayleigh-Ritz in the block: K and M projected, a small generalised eigenproblem
        KX, MX = X.T @ (K @ X), X.T @ (M @ X)
        w, V = np.linalg.eigh(MX)
        keep = w > 1e-14 * w.max()
        T = V[:, keep] / np.sqrt(w[keep])[None, :]
        theta, Y = np.linalg.eigh(T.T @ KX @ T)
        X = X @ (T @ Y)
        if X.shape[1] < b:  # a collapsed block: refill it
            X = np.hstack([X, np.random.default_rng(rng_seed + 1).standard_normal((n, b - X.shape[1]))])
            theta = np.concatenate([theta, np.full(b - theta.size, np.inf)])
    finite = theta[np.isfinite(theta)]
    elastic = finite[finite > RIGID_RTOL * scale]
    info = {"sigma0": sigma0, "ritz": [float(t) for t in theta if np.isfinite(t)]}
    if elastic.size == 0:  # all rigid in the block (a body in many pieces): stay at sigma0
        info["lambda_e"] = None
        return sigma0, F, info
    lam_e = float(elastic.min())
    info["lambda_e"] = lam_e
    sigma = -0.25 * lam_e
    # a clamped body converges as well with a shift nearer zero; a free body does not (its rigid
    # modes' 1/|sigma0| would dwarf the elastic part of the shift-inverted spectrum)
    if elastic.size == finite.size and abs(sigma0) <= 2 * abs(sigma):
        return sigma0, F, info
    F.free()
    return sigma, None, info


def solve_modes(
    model: ElasticModel,
    n: int = 10,
    *,
    sigma: float | None = None,
    backend: str = "auto",
    classify: bool | str = True,
    degenerate_rtol: float = 1e-3,
    tol: float = 0.0,
    ncv: int | None = None,
) -> Modes:
    """The ``n`` lowest eigenpairs of K x = omega^2 M x on the free DOFs.

    Parameters
    ----------
    model : ElasticModel
    n : int
        Number of modes (>= 1).
    sigma : float, optional
        Shift [rad^2/s^2], negative; default from the body itself (:func:`estimate_shift`:
        a few inverse-iteration steps on a factorised K + |sigma0| M).
    backend : str
        Factorisation backend (see :mod:`femgran.fem.solvers`).
    classify : {"beam", "auto", "none"} or bool
        ``"beam"`` (or True, the default: the magnets' labels): flexural / torsional /
        axial / other of a body along y, degenerate flexural pairs rotated to clean x/z
        polarisation. ``"auto"``: those beam labels along the axis the body is
        axisymmetric about (x, y or z), when there is exactly one; otherwise labels by
        kinetic-energy shares (a plate: ``in-plane`` / ``out-of-plane``; a sphere:
        ``spheroidal`` / ``torsional``; else ``other``), see :func:`body_shape`.
        ``"none"`` (or False): no labels but ``rigid``.
        Rigid-body modes are labelled ``rigid`` in every case.
    degenerate_rtol : float
        Relative frequency difference below which two flexural modes form a pair.
    tol : float
        ARPACK tolerance (0 = machine precision).
    ncv : int, optional
        Lanczos basis size (ARPACK's default ``max(2 k + 1, 20)``).

    Returns
    -------
    Modes

    Raises
    ------
    ValueError
        For n < 1 or n >= the number of DOFs, a non-negative shift, or an unknown ``classify``.
    ComputationError
        If ARPACK does not converge or a returned pair's backward error exceeds
        :data:`BACKWARD_ERROR_MAX` (see :func:`backward_errors`).
    """
    mode = {True: "beam", False: "none"}.get(classify, classify) if isinstance(classify, bool) else classify
    if mode not in CLASSIFY:
        raise ValueError(f"classify must be one of {CLASSIFY}, got {classify!r}")
    K, M = model.reduced()
    nd = K.shape[0]
    if not 1 <= n < nd - 1:
        raise ValueError(f"number of modes must be in [1, {nd - 2}], got {n}")
    if sigma is not None and not (math.isfinite(sigma) and sigma < 0):
        raise ValueError(f"the shift must be negative (K - sigma M positive definite), got {sigma!r}")
    shape = body_shape(model) if mode == "auto" else None
    # the axis through the origin (the magnets): the beam classifier's own frame, exactly
    beam_centre = None if shape is None or not np.any(shape.centre[[i for i in range(3) if "xyz"[i] != shape.axis]]) \
        else shape.centre
    beam_axis = ("y" if mode == "beam" else shape.axis if shape is not None and shape.kind == "beam" else None)
    # two extra modes, so that a degenerate pair is not cut in half at the end
    n_want = n
    n = min(n + 2, nd - 2) if mode != "none" else n
    t0 = time.perf_counter()
    F = None
    if sigma is None:
        sigma, F, _ = estimate_shift(K, M, backend=backend)
    t_shift = time.perf_counter() - t0
    if F is None:
        F = factorize((K - sigma * M).tocsr(), backend)
    t1 = time.perf_counter()
    try:
        lam, X = sla.eigsh(K, k=n, M=M, sigma=sigma, OPinv=F.as_operator(), which="LM", tol=tol, ncv=ncv)
    except sla.ArpackNoConvergence as exc:
        raise ComputationError(f"eigsh did not converge: {exc}") from exc
    finally:
        F.free()
    t2 = time.perf_counter()
    order = np.argsort(lam)
    lam, X = lam[order], X[:, order]
    # M-normalise (ARPACK's vectors are, up to round-off)
    X = X / np.sqrt(np.einsum("ij,ij->j", X, M @ X))[None, :]
    raw = backward_errors(K, M, X, lam)
    if not np.all(np.isfinite(raw)) or raw.max() > BACKWARD_ERROR_MAX:
        raise ComputationError(f"eigenpair check failed: max backward error {raw.max():.2e} "
                               f"(> {BACKWARD_ERROR_MAX:g})")
    full = model.expand(X)
    kinds = ("other",) * n
    pol = (None,) * n
    frac = np.zeros((n, 4))
    timings = {"shift": t_shift, "factorize": t1 - t0 - t_shift, "lanczos": t2 - t1}
    scale = stiffness_scale(K, M)
    exact = _modes(K, M, X, full, lam, kinds, pol, frac, n_want, sigma, F.backend, timings, scale,
                   "none" if mode == "none" else "energy", None)
    if mode == "none":
        return exact
    if beam_axis is None:  # energy shares: no rotation, the exact pairs themselves
        kinds, frac = _energy_labels(model, full, shape)
        return replace(exact, kinds=_rigid_first(exact, kinds[:n_want]), fractions=frac[:n_want],
                       classification=shape.kind if shape is not None else "energy", axis=shape.axis)
    # a copy: the rotation works in place, and the exact pairs are kept as they are
    full, lam, kinds, pol, frac = _classify_and_clean(model, full.copy(), lam, degenerate_rtol,
                                                      axis="xyz".index(beam_axis),
                                                      centre=None if mode == "beam" else beam_centre)
    rotated = _modes(K, M, model.restrict(full), full, lam, kinds, pol, frac, n_want, sigma, F.backend, timings,
                     scale, "beam", beam_axis)
    same = np.array_equal(rotated.shapes, exact.shapes)
    # the residuals reported are the computed pairs'; the rotated vectors' are kept apart (a
    # rotated near-degenerate pair is no longer a pair of eigenvectors: its splitting shows there)
    return replace(rotated, residuals=exact.residuals, rotation_residuals=rotated.residuals,
                   unrotated=None if same else exact)


def _rigid_first(modes: Modes, kinds) -> tuple:
    """Energy labels, with the rigid modes (already marked in ``modes``) kept rigid."""
    return tuple("rigid" if k0 == "rigid" else k for k0, k in zip(modes.kinds, kinds))


def _modes(K, M, X, full, lam, kinds, pol, frac, n, sigma, backend, timings, scale, classification,
           axis) -> Modes:
    """The first n pairs as Modes; residuals are the backward errors of the returned vectors (a
    rotated degenerate pair carries its tiny frequency splitting in them)."""
    X, lam, full = X[:, :n], lam[:n], full[:, :n]
    res = backward_errors(K, M, X, lam)
    orth = float(np.abs(X.T @ (M @ X) - np.eye(n)).max())
    rigid = (lam <= 1e-8 * max(abs(lam).max(), 1e-300)) | (np.abs(lam) <= RIGID_RTOL * scale)
    freqs = np.sqrt(np.clip(lam, 0.0, None)) / (2 * math.pi)
    kinds = tuple("rigid" if r else k for r, k in zip(rigid, kinds[:n]))
    return Modes(frequencies=freqs, shapes=full, kinds=kinds, polarisation=tuple(pol[:n]), fractions=frac[:n],
                 residuals=res, orthogonality_error=orth, sigma=float(sigma), backend=backend, timings_s=timings,
                 classification=classification, axis=axis)


def _residuals(K, M, X, lam):
    """The earlier measure, ||K x - lam M x||_2 / ||K x||_2 (not used for the check any more: it is
    not scale-aware; kept for comparisons in benchmarks)."""
    KX = K @ X
    MX = M @ X
    scale = np.linalg.norm(KX, axis=0)
    floor = np.linalg.norm(MX, axis=0) * max(abs(lam).max(), 1e-300)
    scale = np.maximum(scale, 1e-6 * floor)
    return np.linalg.norm(KX - MX * lam[None, :], axis=0) / scale


def solve_modes_up_to(model: ElasticModel, f_cutoff_Hz: float, *, start: int = 8, max_modes: int = MAX_MAGNET_MODES,
                      **kwargs) -> Modes:
    """Modes until the highest computed one reaches ``f_cutoff_Hz`` (doubling the count; at most
    ``max_modes`` or a quarter of the DOFs). Other keywords go to :func:`solve_modes`."""
    k = start
    while True:
        modes = solve_modes(model, k, **kwargs)
        if modes.frequencies[-1] >= f_cutoff_Hz or k >= max_modes or k >= model.ndof // 4:
            return modes
        k = min(2 * k, max_modes)


# ----------------------------------------------------------------------------- the body's shape


@dataclass(frozen=True)
class BodyShape:
    """What :func:`body_shape` sees in a mesh: how ``classify="auto"`` labels its modes.

    Attributes
    ----------
    kind : {"beam", "plate", "sphere", "solid"}
        ``beam``: axisymmetric about exactly one coordinate axis (a cylinder, a ring, a
        disc: beam labels along it); ``sphere``: axisymmetric about all three; ``plate``: not
        axisymmetric, its smallest bounding-box extent at most half the middle one; ``solid``:
        anything else.
    axis : str or None
        ``"x"``, ``"y"`` or ``"z"``: the symmetry axis (beam) or the plate's normal.
    centre : ndarray, shape (3,)
        Bounding-box centre [m] (the axis passes through it; the sphere's centre).
    """

    kind: str
    axis: str | None
    centre: np.ndarray


def _boundary_nodes(mesh) -> np.ndarray:
    """Corner nodes on the body's boundary (faces of one tetrahedron only)."""
    t = mesh.tets[:, :4]
    faces = np.concatenate([t[:, [0, 1, 2]], t[:, [0, 1, 3]], t[:, [0, 2, 3]], t[:, [1, 2, 3]]])
    faces = np.sort(faces, axis=1)
    uniq, counts = np.unique(faces, axis=0, return_counts=True)
    return np.unique(uniq[counts == 1])


def _axisymmetric_about(p: np.ndarray, centre: np.ndarray, a: int, tol: float = 0.08) -> bool:
    """Whether boundary points ``p`` look the same in every direction around axis ``a`` through ``centre``.

    The angular harmonics m = 1..4 of the boundary nodes, weighted by r^2 (the distance from the
    axis squared), are compared with their sum: |sum r^2 e^{i m theta}| / sum r^2 is ~1/sqrt(N)
    (<= 0.03 measured on spheres and cylinders) for a surface of revolution, 0.3 (m = 4) for a
    square plate about its normal, 0.5 (m = 2) for a cylinder about a transverse axis.
    """
    b, c = [i for i in range(3) if i != a]
    u, v = p[:, b] - centre[b], p[:, c] - centre[c]
    r2 = u * u + v * v
    total = r2.sum()
    if total <= 0:
        return False
    th = np.arctan2(v, u)
    return all(abs((r2 * np.exp(1j * m * th)).sum()) / total < tol for m in (1, 2, 3, 4))


def body_shape(model: ElasticModel) -> BodyShape:
    """Beam (axisymmetric about one coordinate axis), sphere, plate or solid: see :class:`BodyShape`.

    Only the coordinate axes are tried (a tilted cylinder is a ``solid``), through the
    bounding-box centre.
    """
    mesh = model.mesh
    p = mesh.points[_boundary_nodes(mesh)]
    lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
    centre = 0.5 * (lo + hi)
    centre = np.where(np.abs(centre) <= 1e-9 * np.ptp(mesh.points, axis=0).max(), 0.0, centre)
    sym = [a for a in range(3) if _axisymmetric_about(p, centre, a)]
    if len(sym) == 1:
        return BodyShape("beam", "xyz"[sym[0]], centre)
    if len(sym) == 3:
        return BodyShape("sphere", None, centre)
    ext = hi - lo
    order = np.argsort(ext)
    if ext[order[0]] <= 0.5 * ext[order[1]]:
        return BodyShape("plate", "xyz"[order[0]], centre)
    return BodyShape("solid", None, centre)


def _energy_labels(model: ElasticModel, full: np.ndarray, shape: BodyShape | None):
    """Labels from kinetic-energy shares (lumped-mass weights, as the beam classifier).

    fractions[:, :3] = shares of the kinetic energy in u_x, u_y, u_z; fractions[:, 3] = the
    share normal to a plate (``plate``) or radial (``sphere``), else 0. A plate mode is
    ``out-of-plane`` when the normal share is >= 1/2, else ``in-plane``; a sphere mode
    ``torsional`` when its radial share is below 2 % (torsional modes of a sphere have
    u_r = 0), else ``spheroidal``; any other body's modes are ``other``.
    """
    W = model.M.diagonal()[0::3]
    U = full.reshape(-1, 3, full.shape[1])
    e = np.einsum("n,ncm->cm", W, U * U)
    total = np.maximum(e.sum(axis=0), 1e-300)
    frac = np.zeros((full.shape[1], 4))
    frac[:, :3] = (e / total).T
    kind = shape.kind if shape is not None else "solid"
    if kind == "plate":
        frac[:, 3] = frac[:, "xyz".index(shape.axis)]
        kinds = tuple("out-of-plane" if f >= 0.5 else "in-plane" for f in frac[:, 3])
    elif kind == "sphere":
        d = model.node_coordinates - shape.centre[None, :]
        rn = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
        ur = np.einsum("nc,ncm->nm", rn, U)
        frac[:, 3] = np.einsum("n,nm->m", W, ur * ur) / total
        kinds = tuple("torsional" if f < 0.02 else "spheroidal" for f in frac[:, 3])
    else:
        kinds = ("other",) * full.shape[1]
    return kinds, frac


# ----------------------------------------------------------------------------- classification


def _section_families(xyz: np.ndarray) -> list[np.ndarray]:
    """Beam-like section motions at nodes: arrays (nnodes, 3, nfields) per family."""
    x, z = xyz[:, 0], xyz[:, 2]
    one, zero = np.ones_like(x), np.zeros_like(x)
    ex = np.stack([one, zero, zero], axis=1)
    ey = np.stack([zero, one, zero], axis=1)
    ez = np.stack([zero, zero, one], axis=1)
    bend_x = np.stack([ex, ey * x[:, None]], axis=2)  # translation x + section rotation about z
    bend_z = np.stack([ez, ey * z[:, None]], axis=2)
    torsion = np.stack([np.stack([z, zero, -x], axis=1)], axis=2)  # rotation about y
    axial = ey[:, :, None]
    return [bend_x, bend_z, torsion, axial]


def _captured(U, W, B, slices):
    """Gram matrices G (m, m) of the slice-wise least-squares projections of modes U onto family B.

    U: (nnodes, 3, m) mode fields, W: (nnodes,) weights, B: (nnodes, 3, nf).
    Returns G with G_ij = sum_s c_s(i)^T (B^T W B)_s c_s(j) (G_ii = captured energy of mode i).
    """
    m = U.shape[2]
    G = np.zeros((m, m))
    for idx in slices:
        Bs = B[idx]  # (ns, 3, nf)
        w = W[idx]
        A = np.einsum("n,nci,ncj->ij", w, Bs, Bs)
        if not np.all(np.isfinite(A)) or np.linalg.cond(A) > 1e12:
            continue
        r = np.einsum("n,nci,ncm->im", w, Bs, U[idx])  # (nf, m)
        G += r.T @ np.linalg.solve(A, r)
    return G


def _axis_frame(axis: int) -> list[int]:
    """Component order (first transverse, axis, second transverse): [0, 1, 2] for the y axis."""
    b, c = [i for i in range(3) if i != axis]
    return [b, axis, c]


def classify_modes(model: ElasticModel, shapes: np.ndarray, *, axis: int = 1, centre=None):
    """Kinetic-energy shares of beam-like section motions, per mode.

    The body is cut into slices normal to y (about half an element thick); in
    each slice the mode is fitted, in the mass-weighted least-squares sense, by
    (a) translation in x with rotation of the section about z, (b) the same in
    z, (c) rotation about y, (d) translation in y. The captured share of the
    kinetic energy is close to 1 for bending, torsional and axial modes of a
    beam-like body and small for section-deforming ("other") modes. Works for
    any body with its axis along y, not only cylinders; ``axis`` (0, 1, 2) and ``centre``
    (a point of the axis, default the origin) classify along another axis, with
    (first transverse, axis, second transverse) in place of (x, y, z).

    Returns
    -------
    fractions : ndarray, shape (n, 4)
        Shares for bending x, bending z, torsion, axial.
    grams : list of ndarray
        The family Gram matrices (used to rotate degenerate pairs).
    """
    U, W, slices, families = _prepare_classification(model, shapes, axis, centre)
    total = np.einsum("n,ncm,ncm->m", W, U, U)
    grams = [_captured(U, W, B, slices) for B in families]
    if model.attachment is not None:
        # the attached body's kinetic energy, per family, in the units of W (the consistent-mass
        # diagonal carries about half the mass: scale by its share of the body's own mass)
        scale = W.sum() / model.M[0::3, 0::3].sum()
        g_body, t_body = model.attachment.family_grams(model.restrict(shapes))
        total = total + scale * t_body
        grams = [G + scale * Gb for G, Gb in zip(grams, g_body)]
    fr = np.stack([np.diag(G) / total for G in grams], axis=1)
    return fr, grams


def _prepare_classification(model, shapes, axis=1, centre=None):
    xyz = model.node_coordinates
    W = model.M.diagonal()[0::3]  # consistent-mass diagonal: positive for P1 and P2
    U = shapes.reshape(-1, 3, shapes.shape[1])
    if axis != 1 or centre is not None:  # the axis' own frame (the magnets' y frame is left as it is)
        perm = _axis_frame(axis)
        xyz = xyz[:, perm] - (0.0 if centre is None else np.asarray(centre)[perm][None, :])
        U = U[:, perm, :]
    y = xyz[:, 1]
    tets = model.mesh.tets[:, :4]
    pts = model.mesh.points
    h = np.mean(np.linalg.norm(pts[tets[:, 0]] - pts[tets[:, 1]], axis=1))
    nsl = int(np.clip(round((y.max() - y.min()) / (0.5 * h)), 2, 400))
    edges = np.linspace(y.min(), y.max(), nsl + 1)
    which = np.clip(np.searchsorted(edges, y, side="right") - 1, 0, nsl - 1)
    slices = [np.flatnonzero(which == s) for s in range(nsl)]
    slices = [s for s in slices if s.size >= 6]
    return U, W, slices, _section_families(xyz)


def _classify_and_clean(model, full, lam, rtol, axis=1, centre=None):
    fr, grams = classify_modes(model, full, axis=axis, centre=centre)
    n = lam.size
    bend = fr[:, 0] + fr[:, 1]
    # rotate degenerate bending pairs so that one is pure x, one pure z
    i = 0
    while i < n - 1:
        close = abs(lam[i + 1] - lam[i]) <= 2 * rtol * max(abs(lam[i]), 1e-300)
        if close and bend[i] > 0.5 and bend[i + 1] > 0.5:
            Gx = grams[0][np.ix_([i, i + 1], [i, i + 1])]
            _, V = np.linalg.eigh(0.5 * (Gx + Gx.T))
            V = V[:, ::-1]  # first column: most x-like combination
            full[:, [i, i + 1]] = full[:, [i, i + 1]] @ V
            i += 2
        else:
            i += 1
    fr, _ = classify_modes(model, full, axis=axis, centre=centre)
    K = model.K
    lam = np.einsum("ij,ij->j", full, K @ full)
    order = np.argsort(lam)
    full, lam, fr = full[:, order], lam[order], fr[order]
    kinds, pol = [], []
    for f in fr:
        b = f[0] + f[1]
        best = max((b, "flexural"), (f[2], "torsional"), (f[3], "axial"))
        kind = best[1] if best[0] >= 0.5 else "other"
        kinds.append(kind)
        if kind == "flexural":
            first, _, second = ("xyz"[i] for i in _axis_frame(axis))
            pol.append(first if f[0] >= 0.9 * b else second if f[1] >= 0.9 * b else "mixed")
        else:
            pol.append(None)
    return full, lam, tuple(kinds), tuple(pol), fr
