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
    "rayleigh_lamb_antisymmetric",
    "simply_supported_plate_frequencies",
    "sphere_spheroidal_determinant",
    "sphere_torsional_function",
    "sphere_frequencies",
    "NAFEMS_FV12_HZ",
    "tip_body_cantilever_frequency",
    "free_plate_kirchhoff_frequencies",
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


# ----------------------------------------------------------------------------- public 3D benchmarks


def _even_sin(x2: np.ndarray, d: float) -> np.ndarray:
    """sin(x d) / x as a (real) function of x^2 of either sign."""
    x = np.sqrt(np.asarray(x2, dtype=complex))
    safe = np.where(np.abs(x) < 1e-300, 1.0, x)
    return np.real(np.where(np.abs(x) < 1e-300, d, np.sin(x * d) / safe))


def _even_cos(x2: np.ndarray, d: float) -> np.ndarray:
    """cos(x d) as a (real) function of x^2 of either sign."""
    return np.real(np.cos(np.sqrt(np.asarray(x2, dtype=complex)) * d))


def rayleigh_lamb_antisymmetric(omega, kappa: float, thickness: float, material: Material):
    """The antisymmetric Rayleigh–Lamb function of an elastic plate; its roots in omega are the flexural waves.

    4 k^2 q^2 S(q) C(p) + (q^2 - k^2)^2 S(p) C(q), with p^2 = omega^2/c_L^2 - k^2,
    q^2 = omega^2/c_T^2 - k^2, S(x) = sin(x d)/x, C(x) = cos(x d), d = thickness / 2: the
    equation tan(q d)/tan(p d) = -(q^2 - k^2)^2 / (4 k^2 p q) multiplied out, real for real
    omega (p, q real or imaginary). omega = 0 is a trivial root.
    """
    w = np.asarray(omega, dtype=float)
    cT = material.shear_wave_speed
    cL = cT * math.sqrt(2 * (1 - material.nu) / (1 - 2 * material.nu))
    k2 = kappa * kappa
    p2, q2 = w * w / cL**2 - k2, w * w / cT**2 - k2
    d = 0.5 * thickness
    return 4 * k2 * q2 * _even_sin(q2, d) * _even_cos(p2, d) + (q2 - k2) ** 2 * _even_sin(p2, d) * _even_cos(q2, d)


def _first_root(f, lo: float, hi: float, n: int = 4000) -> float:
    """The first sign change of f on a log grid in [lo, hi], refined by brentq."""
    from scipy.optimize import brentq

    x = np.geomspace(lo, hi, n)
    y = f(x)
    idx = np.flatnonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)
    if idx.size == 0:
        raise ValueError("no root in the bracket")
    i = idx[0]
    return brentq(lambda t: float(f(np.array([t]))[0]), x[i], x[i + 1], xtol=1e-14 * x[i], rtol=1e-15)


def simply_supported_plate_frequencies(a: float, thickness: float, material: Material,
                                       n: int = 9, pmax: int = 6) -> list[tuple[float, str, tuple]]:
    """Exact 3D frequencies [Hz] of a square plate a x a x t with the "hard" simple support.

    On each side face the normal-to-plate displacement u_z and the tangential in-plane
    component are zero, the normal in-plane component and its traction free. The fields
    sin/cos(p pi x / a) sin/cos(q pi y / a) times a through-thickness profile then satisfy
    every side condition exactly, so the plate's modes are the infinite plate's guided
    waves at kappa = pi sqrt(p^2 + q^2) / a:

    * flexural (p, q >= 1): the lowest antisymmetric Rayleigh–Lamb root
      (:func:`rayleigh_lamb_antisymmetric`);
    * in-plane shear (SH0; p, q >= 0, not both 0): omega = c_T kappa.

    Higher branches (S0 in-plane extension, higher Lamb and SH branches) start above the
    first several of these for a/t = 10 and are not listed.

    Returns
    -------
    list of (f_Hz, kind, (p, q)), ascending, the first ``n``; kind ``"flexural"`` or ``"shear"``.
    """
    cT = material.shear_wave_speed
    out = []
    for p in range(0, pmax + 1):
        for q in range(0, pmax + 1):
            if p == 0 and q == 0:
                continue
            kap = math.pi * math.hypot(p, q) / a
            out.append((cT * kap / (2 * math.pi), "shear", (p, q)))
            if p >= 1 and q >= 1:
                w = _first_root(lambda w: rayleigh_lamb_antisymmetric(w, kap, thickness, material),
                                1e-4 * cT * kap, 0.9999 * cT * kap)
                out.append((w / (2 * math.pi), "flexural", (p, q)))
    out.sort(key=lambda r: r[0])
    return out[:n]


def _sph_jn(n: int, x: np.ndarray, derivative: int = 0) -> np.ndarray:
    """Spherical Bessel j_n and its first two derivatives (the second from Bessel's equation)."""
    from scipy.special import spherical_jn

    if derivative < 2:
        return spherical_jn(n, x, derivative=bool(derivative))
    j, dj = spherical_jn(n, x), spherical_jn(n, x, derivative=True)
    return -2.0 / x * dj - (1.0 - n * (n + 1) / x**2) * j


def sphere_spheroidal_determinant(eta, n: int, nu: float) -> np.ndarray:
    """Lamb's frequency function of the spheroidal modes of a free sphere (radius 1), eta = omega R / c_T.

    u = grad phi + curl curl (r chi), phi = A j_n(h r) Y_n, chi = B j_n(k r) Y_n,
    h = omega / c_L, k = omega / c_T; the traction-free conditions sigma_rr = sigma_rtheta = 0
    at r = R are a 2 x 2 system in (A, B) whose determinant is returned (n = 0: sigma_rr alone,
    the breathing modes). Its roots are the spheroidal frequencies (Lamb 1882).
    """
    eta = np.asarray(eta, dtype=float)
    k = eta  # R = 1, c_T = 1
    ratio2 = (1 - 2 * nu) / (2 * (1 - nu))  # (c_T / c_L)^2
    h = eta * math.sqrt(ratio2)
    mu, lam = 1.0, 2 * nu / (1 - 2 * nu)  # lam / mu
    f, f1, f2 = _sph_jn(n, h), h * _sph_jn(n, h, 1), h * h * _sph_jn(n, h, 2)
    g, g1, g2 = _sph_jn(n, k), k * _sph_jn(n, k, 1), k * k * _sph_jn(n, k, 2)
    L = n * (n + 1)
    a11 = -lam * h * h * f + 2 * mu * f2
    if n == 0:
        return a11
    a12 = 2 * mu * L * (g1 - g)
    a21 = 2 * (f1 - f)
    a22 = g2 + (L - 2) * g
    return a11 * a22 - a12 * a21


def sphere_torsional_function(eta, n: int) -> np.ndarray:
    """Lamb's torsional frequency function of a free sphere: eta j_n'(eta) - j_n(eta) (eta = omega R / c_T)."""
    eta = np.asarray(eta, dtype=float)
    return eta * _sph_jn(n, eta, 1) - _sph_jn(n, eta)


def sphere_frequencies(radius: float, material: Material, f_max_Hz: float, n_max: int = 8):
    """Exact natural frequencies [Hz] of a free elastic sphere below ``f_max_Hz`` (Lamb 1882).

    Spheroidal multiplets S(n, l) (n >= 0, multiplicity 2 n + 1; n = 1's zero root is the rigid
    translation) and torsional T(n, l) (n >= 1; n = 1's zero root is the rigid rotation), the
    roots of :func:`sphere_spheroidal_determinant` and :func:`sphere_torsional_function`.

    Returns
    -------
    list of (f_Hz, kind, n, multiplicity), ascending; kind ``"spheroidal"`` or ``"torsional"``.
    """
    from scipy.optimize import brentq

    cT = material.shear_wave_speed
    eta_max = 2 * math.pi * f_max_Hz * radius / cT
    out = []
    grid = np.linspace(1e-3, eta_max, max(2000, int(400 * eta_max)))
    for n in range(0, n_max + 1):
        funcs = [("spheroidal", lambda e, n=n: sphere_spheroidal_determinant(e, n, material.nu))]
        if n >= 1:
            funcs.append(("torsional", lambda e, n=n: sphere_torsional_function(e, n)))
        for kind, fn in funcs:
            y = fn(grid)
            for i in np.flatnonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0):
                e = brentq(lambda t: float(fn(np.array([t]))[0]), grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
                out.append((e * cT / (2 * math.pi * radius), kind, n, 2 * n + 1))
    out.sort(key=lambda r: r[0])
    return out


def free_plate_kirchhoff_frequencies(a: float, b: float, thickness: float, material: Material, n: int = 6,
                                     terms: int = 20) -> np.ndarray:
    """The first ``n`` nonzero bending frequencies [Hz] of a free rectangular Kirchhoff plate a x b.

    Rayleigh-Ritz with the products P_i(x) P_j(y) of Legendre polynomials of degree < ``terms``
    (complete polynomials: the three rigid modes w = 1, x, y are in the space and come out at
    zero), Gauss quadrature exact for the polynomial integrands. Upper bounds that converge
    fast: for the square plate with nu = 0.3 the first nine values agree to 6 digits between
    12 and 30 terms, lambda = omega a^2 sqrt(rho t / D) = 13.468, 19.596, 24.270, 34.801 (x2),
    61.093 (x2), 63.686, 69.265. The thin-plate limit of a free 3D plate, for NAFEMS FV12.
    """
    from numpy.polynomial import legendre as leg

    D = material.E * thickness**3 / (12.0 * (1.0 - material.nu**2))
    xq, wq = leg.leggauss(terms + 4)

    def gram(length):
        s = length / 2.0
        rows = []
        for k in range(terms):
            c = np.zeros(terms)
            c[k] = 1.0
            rows.append([leg.legval(xq, c), leg.legval(xq, leg.legder(c)) / s,
                         leg.legval(xq, leg.legder(c, 2)) / s**2])
        P = np.array(rows)  # (terms, 3 derivatives, quadrature points)
        w = wq * s
        return {(p, q): (P[:, p] * w) @ P[:, q].T for p in range(3) for q in range(3)}

    X, Y = gram(a), gram(b)
    kr = np.kron
    K = D * (kr(X[2, 2], Y[0, 0]) + kr(X[0, 0], Y[2, 2])
             + material.nu * (kr(X[2, 0], Y[0, 2]) + kr(X[0, 2], Y[2, 0]))
             + 2.0 * (1.0 - material.nu) * kr(X[1, 1], Y[1, 1]))
    M = material.rho * thickness * kr(X[0, 0], Y[0, 0])
    lam = sla.eigh(K, M, eigvals_only=True, subset_by_index=[0, n + 2])
    return np.sqrt(np.abs(lam[3:])) / (2.0 * math.pi)


#: NAFEMS FV12 (free thin square plate 10 x 10 x 0.05 m, E 200 GPa, nu 0.3, rho 8000 kg/m^3): the
#: published reference frequencies [Hz] of the first six elastic modes (modes 4-9 of the plate-element
#: model, 7-12 of a 3D solid after its six rigid modes). Source: NAFEMS R0015, "Selected benchmarks
#: for natural frequency analysis" (1987), test FV12, as tabulated in Altair OptiStruct's verification
#: problem OS-V:0420 and Dassault's CATIA "Free Thin Square Plate" test. Thin-plate values, 4 digits.
#: The first three are the converged Kirchhoff eigenvalues (free_plate_kirchhoff_frequencies: 1.62165,
#: 2.35950, 2.92228, within 2.2e-4); the 4.233 pair and 7.416 are not: the converged thin-plate values
#: are 4.19024 (x2) and 7.35600 (x2), 1.02 % and 0.82 % lower, and a converged 3D solid goes there
#: (docs/validation.md, Benchmarks). 7.416 is the first member of the 7.356 pair.
NAFEMS_FV12_HZ = (1.622, 2.360, 2.922, 4.233, 4.233, 7.416)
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
