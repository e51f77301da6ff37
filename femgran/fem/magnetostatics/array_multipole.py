"""An independent route for linear beads: spherical-harmonic multipoles on the magnets' exact field.

Every bead (a sphere of relative permeability μ_r, radius R) answers an applied potential
Σ c_lm (r/R)^l Y_lm with the exterior potential Σ s_l c_lm (R/r)^(l+1) Y_lm,
s_l = -(μ_r - 1) l / (μ_r l + l + 1) (continuity of ψ and of μ ∂ψ/∂r at r = R). The applied
potential of bead i is the magnets' (magpylib's exact cylinder field, its radial component
projected on Y_lm at r = R: H_r = -Σ c_lm l/R Y_lm) plus the other beads' exterior potentials
(projected directly), so the coefficients solve one dense linear system. Projections are exact for
band-limited data on a Gauss–Legendre x uniform grid. Forces: the Maxwell stress of the total field
on each sphere's outer surface. The magnets are rigid (μ_rec = 1). Valid for gaps large enough that
degree ``lmax`` resolves the field between neighbours (the error falls like ((R + g/2)/(R + g))^lmax
... in practice: converge in ``lmax``).

Frame: as the FEM (x along the chain, y vertical, magnet bases at y = 0).
"""

from __future__ import annotations

import numpy as np

from .model import MU0

__all__ = ["multipole_array_force"]


def _grid(L: int):
    x, w = np.polynomial.legendre.leggauss(L + 1)
    nphi = 2 * L + 2
    phi = 2 * np.pi * np.arange(nphi) / nphi
    th = np.arccos(x)
    T, P = np.meshgrid(th, phi, indexing="ij")
    W = np.outer(w, np.full(nphi, 2 * np.pi / nphi))
    return T.ravel(), P.ravel(), W.ravel()


def _lm(L: int):
    return [(l, m) for l in range(L + 1) for m in range(-l, l + 1)]


def _Y(lm, th, ph) -> np.ndarray:
    from scipy.special import sph_harm_y

    return np.array([sph_harm_y(l, m, th, ph) for l, m in lm])  # (nlm, npts)


def _local(pts, c):
    """Spherical coordinates (r, θ, φ) of points about centre c, the local polar axis y (the magnets')."""
    d = pts - c
    r = np.linalg.norm(d, axis=1)
    th = np.arccos(np.clip(d[:, 1] / r, -1, 1))
    ph = np.arctan2(d[:, 0], d[:, 2])  # azimuth in the z-x plane
    return r, th, ph


def _surface(c, R, th, ph):
    """Points on the sphere (centre c, radius R) at local angles θ (from +y), φ (from +z towards +x)."""
    s = np.sin(th)
    return c + R * np.stack([s * np.sin(ph), np.cos(th), s * np.cos(ph)], axis=1)


def multipole_array_force(diameter, height, centres_x, polarity_signs, bead_diameter, gap, mu_r, Br_T, lmax=24):
    """Forces [N] on linear spherical beads above coaxial cylinder magnets (rigid magnetisation).

    Parameters
    ----------
    diameter, height : float
        The magnets' [m]; magnet k is centred at x = ``centres_x[k]``, base at y = 0, axis y.
    centres_x : sequence of float
        Bead (= magnet) centres along x [m].
    polarity_signs : sequence of ±1
        Magnetisation direction of each magnet (+1: +y).
    bead_diameter, gap : float
        [m]; bead centres at y = height + gap + R.
    mu_r, Br_T : float
        Beads' relative permeability; the magnets' remanence [T].
    lmax : int
        Highest degree of the expansion.

    Returns
    -------
    ndarray, shape (N, 3)
        The force on each bead [N] (x, y, z components).
    """
    import magpylib as magpy

    R = 0.5 * bead_diameter
    xs = np.asarray(centres_x, dtype=float)
    N, L = len(xs), int(lmax)
    cs = np.stack([xs, np.full(N, height + gap + R), np.zeros(N)], axis=1)
    lm = _lm(L)
    ls = np.array([l for l, _ in lm])
    s_l = -(mu_r - 1) * ls / (mu_r * ls + ls + 1)
    th, ph, w = _grid(L)
    Yq = _Y(lm, th, ph)  # (nlm, Q)
    proj = np.conj(Yq) * w  # f -> coefficients: proj @ f
    # the magnets (magpylib: axis z; rotate so its axis is our y)
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_euler("x", -90, degrees=True)  # maps magpylib's z onto our y
    mags = [magpy.magnet.Cylinder(polarization=(0, 0, Br_T * sgn), dimension=(diameter, height),
                                  position=(x, 0.5 * height, 0.0), orientation=rot)
            for x, sgn in zip(xs, polarity_signs)]

    def H_mag(pts):
        return np.sum([m.getH(pts) for m in mags], axis=0)

    nlm = len(lm)
    c_mag = np.zeros((N, nlm), dtype=complex)
    for i in range(N):
        pts = _surface(cs[i], R, th, ph)
        n = (pts - cs[i]) / R
        Hr = np.einsum("qc,qc->q", H_mag(pts), n)
        c = proj @ Hr
        c_mag[i] = np.where(ls > 0, -R * c / np.maximum(ls, 1), 0.0)
    # coupling: potential of bead j's unit multipole (l, m) sampled on bead i's surface, projected
    A = np.eye(N * nlm, dtype=complex)
    for i in range(N):
        pts = _surface(cs[i], R, th, ph)
        for j in range(N):
            if i == j:
                continue
            r, t2, p2 = _local(pts, cs[j])
            basis = _Y(lm, t2, p2) * (R / r) ** (ls[:, None] + 1)  # (nlm, Q)
            T = proj @ basis.T  # (nlm_i, nlm_j): coefficient of i's applied potential per unit a_j
            A[i * nlm:(i + 1) * nlm, j * nlm:(j + 1) * nlm] = -s_l[:, None] * T
    rhs = (s_l[None, :] * c_mag).ravel()
    a = np.linalg.solve(A, rhs).reshape(N, nlm)  # exterior coefficients of every bead

    def psi_beads(pts):
        out = np.zeros(len(pts))
        for j in range(N):
            r, t2, p2 = _local(pts, cs[j])
            out += np.real(a[j] @ (_Y(lm, t2, p2) * (R / r) ** (ls[:, None] + 1)))
        return out

    # forces: Maxwell stress on each sphere's outer surface, a finer grid for the quadratic integrand
    th2, ph2, w2 = _grid(L + 8)
    F = np.zeros((N, 3))
    h = 1e-5 * R
    for i in range(N):
        pts = _surface(cs[i], R * (1 + 1e-9), th2, ph2)
        n = (pts - cs[i]) / np.linalg.norm(pts - cs[i], axis=1)[:, None]
        H = H_mag(pts)
        for k in range(3):
            e = np.zeros(3)
            e[k] = h
            H[:, k] -= (psi_beads(pts + e) - psi_beads(pts - e)) / (2 * h)
        Hn = np.einsum("qc,qc->q", H, n)
        traction = MU0 * (H * Hn[:, None] - 0.5 * np.einsum("qc,qc->q", H, H)[:, None] * n)
        F[i] = (traction * (w2 * R**2)[:, None]).sum(axis=0)
    return F
