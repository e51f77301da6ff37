"""Closed forms and independent beam models for checking the magnet FEM (SI units)."""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from ..materials import Material

__all__ = [
    "torsional_frequencies",
    "timoshenko_shear_coefficient",
    "timoshenko_cantilever_frequencies",
    "timoshenko_tip_compliance",
    "axial_compliance",
    "tip_body_cantilever_frequency",
]


def torsional_frequencies(H: float, material: Material, n: int = 3) -> np.ndarray:
    """Exact torsional frequencies [Hz] of a clamped–free circular cylinder of height H [m].

    f_m = (2m - 1) c_T / (4H), c_T = sqrt(G / rho): the field u = r theta(y) e_theta
    with theta(y) = sin((2m - 1) pi y / (2H)) solves 3D elasticity exactly with a
    traction-free side and top and a clamped base, for any diameter.
    """
    m = np.arange(1, n + 1)
    return (2 * m - 1) * material.shear_wave_speed / (4.0 * H)


def timoshenko_shear_coefficient(nu: float) -> float:
    """Cowper's shear coefficient of a solid circular section, 6 (1 + nu) / (7 + 6 nu)."""
    return 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu)


def timoshenko_cantilever_frequencies(D: float, H: float, material: Material, n: int = 3,
                                      elements: int = 400) -> np.ndarray:
    """Bending frequencies [Hz] of a clamped–free Timoshenko beam of circular section.

    A converged 1D finite-element solution (``elements`` two-node elements with
    linked interpolation, which is exact for the static Timoshenko beam, so no
    shear locking) of the beam equations with EI, kappa G A, rho A and rotary
    inertia rho I; independent of the 3D model.
    """
    R = D / 2
    A = math.pi * R**2
    Iz = math.pi * R**4 / 4
    E, G, rho = material.E, material.shear_modulus, material.rho
    kGA = timoshenko_shear_coefficient(material.nu) * G * A
    L = H / elements
    phi = 12 * E * Iz / (kGA * L**2)
    # exact (interdependent interpolation) Timoshenko element, DOFs (w1, th1, w2, th2)
    k = E * Iz / ((1 + phi) * L**3) * np.array([
        [12, 6 * L, -12, 6 * L],
        [6 * L, (4 + phi) * L**2, -6 * L, (2 - phi) * L**2],
        [-12, -6 * L, 12, -6 * L],
        [6 * L, (2 - phi) * L**2, -6 * L, (4 + phi) * L**2]])
    # consistent mass: translational + rotary inertia, evaluated by Gauss quadrature of the shape functions
    m = _timoshenko_mass(L, phi, rho * A, rho * Iz)
    ndof = 2 * (elements + 1)
    Kg = np.zeros((ndof, ndof))
    Mg = np.zeros((ndof, ndof))
    for e in range(elements):
        s = slice(2 * e, 2 * e + 4)
        Kg[s, s] += k
        Mg[s, s] += m
    Kg, Mg = Kg[2:, 2:], Mg[2:, 2:]  # clamp w = theta = 0 at y = 0
    w2 = sla.eigh(Kg, Mg, eigvals_only=True, subset_by_index=[0, n - 1])
    return np.sqrt(w2) / (2 * math.pi)


def _timoshenko_mass(L, phi, rhoA, rhoI):
    """Consistent mass of the interdependent-interpolation Timoshenko element (5-point Gauss)."""
    xg, wg = np.polynomial.legendre.leggauss(6)
    M = np.zeros((4, 4))
    c = 1.0 / (1.0 + phi)
    for xi, wi in zip(xg, wg):
        s = 0.5 * (xi + 1.0)  # in [0, 1]
        # transverse displacement shape functions (Friedman & Kosmatka 1993)
        Nw = c * np.array([
            2 * s**3 - 3 * s**2 - phi * s + 1 + phi,
            L * (s**3 - (2 + phi / 2) * s**2 + (1 + phi / 2) * s),
            -2 * s**3 + 3 * s**2 + phi * s,
            L * (s**3 - (1 - phi / 2) * s**2 - (phi / 2) * s)])
        Nt = c * np.array([
            (6 * s**2 - 6 * s) / L,
            3 * s**2 - (4 + phi) * s + 1 + phi,
            (-6 * s**2 + 6 * s) / L,
            3 * s**2 - (2 - phi) * s])
        M += 0.5 * wi * L * (rhoA * np.outer(Nw, Nw) + rhoI * np.outer(Nt, Nt))
    return M


def timoshenko_tip_compliance(D: float, H: float, material: Material) -> float:
    """Lateral tip compliance [m/N] of a clamped–free Timoshenko beam: H^3/(3EI) + H/(kappa G A)."""
    R = D / 2
    A = math.pi * R**2
    Iz = math.pi * R**4 / 4
    kGA = timoshenko_shear_coefficient(material.nu) * material.shear_modulus * A
    return H**3 / (3 * material.E * Iz) + H / kGA


def axial_compliance(D: float, H: float, material: Material) -> float:
    """Axial compliance [m/N] of a bar, H / (E A)."""
    return H / (material.E * math.pi * (D / 2) ** 2)


def tip_body_cantilever_frequency(D: float, H: float, material: Material, mass: float, inertia: float = 0.0,
                                  offset: float = 0.0, *, timoshenko: bool = True) -> float:
    """First bending frequency [Hz] of a clamped–free beam carrying a rigid body at its tip.

    The body (``mass`` [kg], rotary ``inertia`` [kg m^2] about its centre, which sits
    ``offset`` [m] beyond the tip on the axis) moves with the tip section: its centre
    by w + e psi, its rotation psi. The beam is Timoshenko (EI, kappa G A, rho A,
    rho I; Euler–Bernoulli with ``timoshenko=False``), solved exactly: the state
    y = (w, psi, M, V) obeys y' = A(omega) y,

        w' = psi + V / (kappa G A),  psi' = M / EI,  M' = -V - rho I omega^2 psi,  V' = -rho A omega^2 w,

    so y(H) = expm(A H) y(0) with w = psi = 0 at the clamp, and the tip conditions
    (virtual work of the body's inertia)

        V(H) = omega^2 m (w + e psi),   M(H) = omega^2 [m e (w + e psi) + J psi]

    make a 2 x 2 determinant whose first zero (bracketed on a log grid, then
    ``brentq``) is the frequency. Independent of the 3D FEM and of
    :func:`timoshenko_cantilever_frequencies` (a 1D FE model).
    """
    from scipy.optimize import brentq

    R = D / 2
    A = math.pi * R**2
    Iz = math.pi * R**4 / 4
    E, G, rho = material.E, material.shear_modulus, material.rho
    kGA = timoshenko_shear_coefficient(material.nu) * G * A if timoshenko else math.inf
    rI = rho * Iz if timoshenko else 0.0
    m, J, e = float(mass), float(inertia), float(offset)

    def det(w: float) -> float:
        w2 = w * w
        Amat = np.array([[0.0, 1.0, 0.0, 1.0 / kGA],
                         [0.0, 0.0, 1.0 / (E * Iz), 0.0],
                         [0.0, -rI * w2, 0.0, -1.0],
                         [-rho * A * w2, 0.0, 0.0, 0.0]])
        Y = sla.expm(Amat * H)[:, 2:]  # columns: y(0) = (0, 0, 1, 0) and (0, 0, 0, 1)
        wt, pt, Mt, Vt = Y
        g1 = Vt - w2 * m * (wt + e * pt)
        g2 = Mt - w2 * (m * e * (wt + e * pt) + J * pt)
        return float(g1[0] * g2[1] - g1[1] * g2[0])

    # the body only lowers the first mode: search below the bare Euler–Bernoulli value
    w_top = 1.05 * 1.8751**2 * math.sqrt(E * Iz / (rho * A)) / H**2
    grid = np.geomspace(w_top * 1e-4, w_top, 600)
    vals = [det(w) for w in grid]
    for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
        if fa == 0.0:
            return a / (2 * math.pi)
        if fa * fb < 0:
            return brentq(det, a, b, xtol=1e-14 * b, rtol=1e-13) / (2 * math.pi)
    raise ValueError("no bending frequency found below the bare beam's (a body of negative mass?)")
