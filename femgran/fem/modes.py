"""Elastic eigenmodes: shift-invert Lanczos, checked pairs, mode classification.

The shift is negative, sigma = -(omega_est / 2)^2, with omega_est a physical
estimate of the lowest frequency (beam bending, torsion and axial estimates of
the bounding cylinder): K - sigma M is then positive definite, so a Cholesky-type
factorisation applies, and free bodies (six zero modes) need no special case.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse.linalg as sla

from ..errors import ComputationError
from .elasticity import ElasticModel
from .solvers import factorize

__all__ = ["Modes", "solve_modes", "solve_modes_up_to", "estimate_lowest_frequency", "classify_modes", "KINDS"]

#: Mode kinds returned by the classifier.
KINDS = ("flexural", "torsional", "axial", "other", "rigid")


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
        ``flexural``, ``torsional``, ``axial``, ``other`` (or ``rigid`` for zero modes).
    polarisation : tuple of str or None
        ``"x"`` / ``"z"`` for flexural modes, else None.
    fractions : ndarray, shape (n, 4)
        Share of each mode's kinetic energy captured by beam-like section motions:
        bending in x, bending in z, torsion about y, axial (see :func:`classify_modes`).
    residuals : ndarray, shape (n,)
        ||K x - lambda M x|| / ||K x|| of the computed eigenpairs (||M x|| scale for rigid
        modes); rotating degenerate flexural pairs to x/z does not enter them.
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


def solve_modes(
    model: ElasticModel,
    n: int = 10,
    *,
    sigma: float | None = None,
    backend: str = "auto",
    classify: bool = True,
    degenerate_rtol: float = 1e-3,
    tol: float = 0.0,
) -> Modes:
    """The ``n`` lowest eigenpairs of K x = omega^2 M x on the free DOFs.

    Parameters
    ----------
    model : ElasticModel
    n : int
        Number of modes (>= 1).
    sigma : float, optional
        Shift [rad^2/s^2], negative; default from :func:`estimate_lowest_frequency`.
    backend : str
        Factorisation backend (see :mod:`femgran.fem.solvers`).
    classify : bool
        Classify modes and rotate degenerate flexural pairs to clean x/z polarisation.
    degenerate_rtol : float
        Relative frequency difference below which two flexural modes form a pair.
    tol : float
        ARPACK tolerance (0 = machine precision).

    Returns
    -------
    Modes

    Raises
    ------
    ValueError
        For n < 1 or n >= the number of DOFs, or a non-negative shift.
    ComputationError
        If ARPACK does not converge or a returned pair fails its residual check.
    """
    K, M = model.reduced()
    nd = K.shape[0]
    if not 1 <= n < nd - 1:
        raise ValueError(f"number of modes must be in [1, {nd - 2}], got {n}")
    if sigma is None:
        w_est = 2 * math.pi * estimate_lowest_frequency(model)
        sigma = -(0.5 * w_est) ** 2
    if not (math.isfinite(sigma) and sigma < 0):
        raise ValueError(f"the shift must be negative (K - sigma M positive definite), got {sigma!r}")
    # two extra modes, so that a degenerate pair is not cut in half at the end
    n_want = n
    n = min(n + 2, nd - 2) if classify else n
    t0 = time.perf_counter()
    F = factorize((K - sigma * M).tocsr(), backend)
    t1 = time.perf_counter()
    try:
        lam, X = sla.eigsh(K, k=n, M=M, sigma=sigma, OPinv=F.as_operator(), which="LM", tol=tol)
    except sla.ArpackNoConvergence as exc:
        raise ComputationError(f"eigsh did not converge: {exc}") from exc
    finally:
        F.free()
    t2 = time.perf_counter()
    order = np.argsort(lam)
    lam, X = lam[order], X[:, order]
    # M-normalise (ARPACK's vectors are, up to round-off)
    X = X / np.sqrt(np.einsum("ij,ij->j", X, M @ X))[None, :]
    raw = _residuals(K, M, X, lam)
    if not np.all(np.isfinite(raw)) or raw.max() > 1e-6:
        raise ComputationError(f"eigenpair check failed: max relative residual {raw.max():.2e}")
    full = model.expand(X)
    kinds = ("other",) * n
    pol = (None,) * n
    frac = np.zeros((n, 4))
    timings = {"factorize": t1 - t0, "lanczos": t2 - t1}
    exact = _modes(K, M, X, full, lam, kinds, pol, frac, n_want, sigma, F.backend, timings)
    if not classify:
        return exact
    # a copy: the rotation works in place, and the exact pairs are kept as they are
    full, lam, kinds, pol, frac = _classify_and_clean(model, full.copy(), lam, degenerate_rtol)
    rotated = _modes(K, M, model.restrict(full), full, lam, kinds, pol, frac, n_want, sigma, F.backend, timings)
    same = np.array_equal(rotated.shapes, exact.shapes)
    # the residuals reported are the computed pairs'; the rotated vectors' are kept apart (a
    # rotated near-degenerate pair is no longer a pair of eigenvectors: its splitting shows there)
    return replace(rotated, residuals=exact.residuals, rotation_residuals=rotated.residuals,
                   unrotated=None if same else exact)


def _modes(K, M, X, full, lam, kinds, pol, frac, n, sigma, backend, timings) -> Modes:
    """The first n pairs as Modes; residuals are those of the returned vectors (a rotated
    degenerate pair carries its tiny frequency splitting in them)."""
    X, lam, full = X[:, :n], lam[:n], full[:, :n]
    res = _residuals(K, M, X, lam)
    orth = float(np.abs(X.T @ (M @ X) - np.eye(n)).max())
    rigid = lam <= 1e-8 * max(abs(lam).max(), 1e-300)
    freqs = np.sqrt(np.clip(lam, 0.0, None)) / (2 * math.pi)
    kinds = tuple("rigid" if r else k for r, k in zip(rigid, kinds[:n]))
    return Modes(frequencies=freqs, shapes=full, kinds=kinds, polarisation=tuple(pol[:n]), fractions=frac[:n],
                 residuals=res, orthogonality_error=orth, sigma=float(sigma), backend=backend, timings_s=timings)


def _residuals(K, M, X, lam):
    """||K x - lam M x|| / ||K x|| per column (scaled by ||M x|| max|lam| for zero modes)."""
    KX = K @ X
    MX = M @ X
    scale = np.linalg.norm(KX, axis=0)
    floor = np.linalg.norm(MX, axis=0) * max(abs(lam).max(), 1e-300)
    scale = np.maximum(scale, 1e-6 * floor)
    return np.linalg.norm(KX - MX * lam[None, :], axis=0) / scale


def solve_modes_up_to(model: ElasticModel, f_cutoff_Hz: float, *, start: int = 8, max_modes: int = 240,
                      **kwargs) -> Modes:
    """Modes until the highest computed one reaches ``f_cutoff_Hz`` (doubling the count; at most
    ``max_modes`` or a quarter of the DOFs). Other keywords go to :func:`solve_modes`."""
    k = start
    while True:
        modes = solve_modes(model, k, **kwargs)
        if modes.frequencies[-1] >= f_cutoff_Hz or k >= max_modes or k >= model.ndof // 4:
            return modes
        k = min(2 * k, max_modes)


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


def classify_modes(model: ElasticModel, shapes: np.ndarray):
    """Kinetic-energy shares of beam-like section motions, per mode.

    The body is cut into slices normal to y (about half an element thick); in
    each slice the mode is fitted, in the mass-weighted least-squares sense, by
    (a) translation in x with rotation of the section about z, (b) the same in
    z, (c) rotation about y, (d) translation in y. The captured share of the
    kinetic energy is close to 1 for bending, torsional and axial modes of a
    beam-like body and small for section-deforming ("other") modes. Works for
    any body with its axis along y, not only cylinders.

    Returns
    -------
    fractions : ndarray, shape (n, 4)
        Shares for bending x, bending z, torsion, axial.
    grams : list of ndarray
        The family Gram matrices (used to rotate degenerate pairs).
    """
    U, W, slices, families = _prepare_classification(model, shapes)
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


def _prepare_classification(model, shapes):
    xyz = model.node_coordinates
    W = model.M.diagonal()[0::3]  # consistent-mass diagonal: positive for P1 and P2
    U = shapes.reshape(-1, 3, shapes.shape[1])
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


def _classify_and_clean(model, full, lam, rtol):
    fr, grams = classify_modes(model, full)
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
    fr, _ = classify_modes(model, full)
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
            pol.append("x" if f[0] >= 0.9 * b else "z" if f[1] >= 0.9 * b else "mixed")
        else:
            pol.append(None)
    return full, lam, tuple(kinds), tuple(pol), fr
