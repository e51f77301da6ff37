"""Hertz–Mindlin contact stiffnesses and the chain's dimensionless parameters.

All functions take and return SI values: forces in N, lengths in m, moduli in Pa,
translational stiffnesses in N/m and torsional stiffnesses in N·m (per rad).

The formulas are those of Allein et al. (section II.B): identical spheres loaded by
F0 (bead–bead, K_N, K_S, K_T) and a sphere on the flat face of another material
loaded by F (bead–magnet, K̃_N, K̃_S, K̃_T). The shear formulas equal Mindlin's
8 G* a; the torsional ones are the paper's, kept as printed (Lubkin's no-slip
twist of two identical spheres, (8/3) G a^3 = F0 R (1 - nu), is half the paper's
K_T; the paper's value is what reproduces its figures).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .. import paper
from ..materials import NDFEB, STEEL_440C, Material, _check_finite

__all__ = [
    "ContactStiffness",
    "ChainSetup",
    "effective_modulus",
    "effective_shear_modulus",
    "contact_radius",
    "hertz_identical_spheres",
    "hertz_sphere_on_flat",
    "rough_shear_stiffness",
    "SHEAR_MODELS",
    "substrate_contact",
    "paper_setup",
    "PAPER_F0_N",
    "PAPER_F_N",
    "PAPER_BEAD_DIAMETER_M",
    "PAPER_LAMBDA_M",
]

# the paper's inputs under their historical names (femgran.paper holds them)
PAPER_F0_N = paper.F0_N
PAPER_F_N = paper.F_N
PAPER_BEAD_DIAMETER_M = paper.BEAD_DIAMETER_M
PAPER_LAMBDA_M = paper.LAMBDA_M
#: The bead–magnet shear models: Mindlin, rough contact F / lambda, a given value (the
#: last always last: options that take no value offer the others).
SHEAR_MODELS = ("hertz", "rough", "value")


def _positive(name: str, value: float) -> float:
    value = _check_finite(name, value)
    if value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return value


def _non_negative(name: str, value: float) -> float:
    value = _check_finite(name, value)
    if value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return value


@dataclass(frozen=True)
class ContactStiffness:
    """Linearised stiffnesses of one contact.

    Attributes
    ----------
    normal : float
        Normal stiffness K_N [N/m].
    shear : float
        Tangential (shear) stiffness K_S [N/m].
    torsion : float
        Torsional stiffness about the normal K_T [N·m/rad].
    """

    normal: float
    shear: float
    torsion: float


def effective_modulus(a: Material, b: Material) -> float:
    """Hertz contact modulus E* [Pa]: 1/E* = (1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b."""
    return 1.0 / ((1.0 - a.nu**2) / a.E + (1.0 - b.nu**2) / b.E)


def effective_shear_modulus(a: Material, b: Material) -> float:
    """Mindlin contact shear modulus G* [Pa]: 1/G* = (2 - nu_a)/G_a + (2 - nu_b)/G_b."""
    return 1.0 / ((2.0 - a.nu) / a.shear_modulus + (2.0 - b.nu) / b.shear_modulus)


def contact_radius(F: float, R_eff: float, E_star: float) -> float:
    """Hertz contact radius a = (3 F R_eff / (4 E*))^(1/3) [m].

    Parameters
    ----------
    F : float
        Normal force [N], > 0.
    R_eff : float
        Effective radius [m]: R/2 for two identical spheres, R for a sphere on a flat.
    E_star : float
        Contact modulus [Pa] (:func:`effective_modulus`).
    """
    F = _positive("force F", F)
    R_eff = _positive("effective radius", R_eff)
    E_star = _positive("contact modulus E*", E_star)
    return (3.0 * F * R_eff / (4.0 * E_star)) ** (1.0 / 3.0)


def hertz_identical_spheres(F0: float, R: float, material: Material) -> ContactStiffness:
    """Bead–bead stiffnesses of two identical spheres of radius R [m] pressed by F0 [N].

    K_N = (3 R F0 / 4)^(1/3) E^(2/3) (1 - nu^2)^(-2/3),
    K_S = (6 F0 R)^(1/3) E^(2/3) (1 - nu^2)^(1/3) / ((2 - nu)(1 + nu)),
    K_T = 2 R (1 - nu) F0   (the paper's eq. for the torsional rigidity).

    Examples
    --------
    >>> k = hertz_identical_spheres(4.0, 15.875e-3 / 2, STEEL_440C)
    >>> round(k.normal / 1e7, 3), round(k.shear / 1e6, 2), round(k.torsion, 4)
    (1.05, 8.62, 0.0444)
    """
    F0 = _positive("bead-bead force F0", F0)
    R = _positive("bead radius R", R)
    E, nu = material.E, material.nu
    K_N = (0.75 * R * F0) ** (1 / 3) * E ** (2 / 3) * (1 - nu**2) ** (-2 / 3)
    K_S = (6 * F0 * R) ** (1 / 3) * E ** (2 / 3) * (1 - nu**2) ** (1 / 3) / ((2 - nu) * (1 + nu))
    K_T = 2 * R * (1 - nu) * F0
    return ContactStiffness(K_N, K_S, K_T)


def hertz_sphere_on_flat(F: float, R: float, sphere: Material, flat: Material) -> ContactStiffness:
    """Bead–magnet stiffnesses of a sphere (radius R [m]) on a flat of another material, load F [N].

    K̃_N = 3/2 [4 E1 E2 sqrt(R) / (3 E2 (1 - nu1^2) + 3 E1 (1 - nu2^2))]^(2/3) F^(1/3),
    K̃_S = 8 G* a (Mindlin; the paper's closed form),
    K̃_T = 2 F R [E2 (1 - nu1^2) + E1 (1 - nu2^2)] / (E1 + E2 + E2 nu1 + E1 nu2),
    with 1 = the sphere, 2 = the flat.
    """
    F = _positive("bead-magnet force F", F)
    R = _positive("bead radius R", R)
    E1, n1, E2, n2 = sphere.E, sphere.nu, flat.E, flat.nu
    E_star = effective_modulus(sphere, flat)
    K_N = 1.5 * (4.0 / 3.0 * E_star * math.sqrt(R)) ** (2 / 3) * F ** (1 / 3)
    a = contact_radius(F, R, E_star)
    K_S = 8.0 * effective_shear_modulus(sphere, flat) * a
    K_T = 2 * F * R * (E2 * (1 - n1**2) + E1 * (1 - n2**2)) / (E1 + E2 + E2 * n1 + E1 * n2)
    return ContactStiffness(K_N, K_S, K_T)


def rough_shear_stiffness(F: float, elastic_length: float) -> float:
    """Shear stiffness of a rough multi-contact interface, K̃_S = F / lambda [N/m].

    Parameters
    ----------
    F : float
        Normal load [N], > 0.
    elastic_length : float
        The roughness elastic length lambda [m] (micrometres for the paper's magnets).

    Examples
    --------
    >>> rough_shear_stiffness(10.0, 3e-6)  # the paper's 3.3e6 N/m
    3333333.3333333335
    """
    F = _positive("force F", F)
    elastic_length = _positive("elastic length lambda", elastic_length)
    return F / elastic_length


def substrate_contact(model: str, F: float, R: float, bead: Material, flat: Material, *,
                      elastic_length: float = PAPER_LAMBDA_M, value: float | None = None) -> ContactStiffness:
    """The bead–magnet contact under a shear model: Hertz–Mindlin normal and twist, shear by ``model``.

    This is the one place the shear-model choice is made (CLI, scenes, tables and
    the study call it).

    Parameters
    ----------
    model : {"hertz", "rough", "value"}
        Mindlin's K̃_S, the rough-contact F / lambda, or ``value`` [N/m].
    F : float
        Bead–magnet static force [N].
    R : float
        Bead radius [m].
    bead, flat : Material
        The sphere's and the flat's materials.
    elastic_length : float
        lambda [m] of the rough model.
    value : float, optional
        K̃_S [N/m] for ``model="value"``.
    """
    c = hertz_sphere_on_flat(F, R, bead, flat)
    if model == "hertz":
        return c
    if model == "rough":
        return replace(c, shear=rough_shear_stiffness(F, elastic_length))
    if model == "value":
        if value is None:
            raise ValueError("shear model 'value' needs a K̃_S value (--Kt-S-N-per-m)")
        return replace(c, shear=_non_negative("Kt_S", value))
    raise ValueError(f"shear model must be one of {', '.join(SHEAR_MODELS)}, got {model!r}")


@dataclass(frozen=True)
class ChainSetup:
    """Physical parameters of a bead chain on a substrate (SI).

    Attributes
    ----------
    radius : float
        Bead radius R [m]; the lattice constant is a = 2R.
    bead : Material
        Bead material (gives the mass m = rho 4/3 pi R^3).
    p : float
        Mass-distribution ratio p = m R^2 / I (2.5 for a homogeneous sphere).
    K_N, K_S, K_T : float
        Bead–bead normal, shear [N/m] and torsional [N·m] stiffnesses.
    Kt_N, Kt_S, Kt_T : float
        Bead–substrate normal, shear [N/m] and torsional [N·m] stiffnesses (K̃).
    """

    radius: float
    bead: Material
    p: float
    K_N: float
    K_S: float
    K_T: float
    Kt_N: float
    Kt_S: float
    Kt_T: float

    def __post_init__(self) -> None:
        _positive("bead radius", self.radius)
        _positive("p (mass distribution m R^2 / I)", self.p)
        _positive("K_N", self.K_N)
        _positive("K_S", self.K_S)
        for name in ("K_T", "Kt_N", "Kt_S", "Kt_T"):
            _non_negative(name, getattr(self, name))

    @property
    def lattice_constant(self) -> float:
        """a = 2R [m]."""
        return 2.0 * self.radius

    @property
    def mass(self) -> float:
        """Bead mass m = rho (4/3) pi R^3 [kg]."""
        return self.bead.rho * 4.0 / 3.0 * math.pi * self.radius**3

    @property
    def inertia(self) -> float:
        """Bead moment of inertia I = m R^2 / p [kg m^2]."""
        return self.mass * self.radius**2 / self.p

    @property
    def omega0(self) -> float:
        """Reference angular frequency omega_0 = sqrt(K_S / m) [rad/s]."""
        return math.sqrt(self.K_S / self.mass)

    @property
    def f0_Hz(self) -> float:
        """omega_0 / (2 pi) [Hz]."""
        return self.omega0 / (2.0 * math.pi)

    @property
    def eta1(self) -> float:
        """K_N / K_S."""
        return self.K_N / self.K_S

    @property
    def eta2(self) -> float:
        """K̃_S / K_S."""
        return self.Kt_S / self.K_S

    @property
    def eta3(self) -> float:
        """K̃_N / K_S."""
        return self.Kt_N / self.K_S

    @property
    def eta4(self) -> float:
        """K_T / (K_S R^2)."""
        return self.K_T / (self.K_S * self.radius**2)

    @property
    def eta5(self) -> float:
        """K̃_T / (K_S R^2)."""
        return self.Kt_T / (self.K_S * self.radius**2)

    def with_substrate(self, **changes: float) -> "ChainSetup":
        """Copy with other substrate (or any) stiffnesses, e.g. ``with_substrate(Kt_S=2.36e6)``."""
        return replace(self, **changes)

    def with_eta2(self, eta2: float) -> "ChainSetup":
        """Copy with K̃_S = eta2 K_S."""
        return replace(self, Kt_S=_non_negative("eta2", eta2) * self.K_S)

    def as_dict(self) -> dict:
        """Stiffnesses, dimensionless ratios, f0 and mass as a JSON-ready dict (SI)."""
        return {
            "K_N": self.K_N, "K_S": self.K_S, "K_T": self.K_T,
            "Kt_N": self.Kt_N, "Kt_S": self.Kt_S, "Kt_T": self.Kt_T,
            "eta1": self.eta1, "eta2": self.eta2, "eta3": self.eta3,
            "eta4": self.eta4, "eta5": self.eta5, "p": self.p,
            "f0_Hz": self.f0_Hz, "mass_kg": self.mass,
        }


def paper_setup(
    F0: float = PAPER_F0_N,
    F: float = PAPER_F_N,
    bead_diameter: float = PAPER_BEAD_DIAMETER_M,
    bead: Material = STEEL_440C,
    magnet: Material = NDFEB,
    p: float = paper.P_MASS_RATIO,
    shear_model: str = "hertz",
    elastic_length: float = PAPER_LAMBDA_M,
    Kt_S: float | None = None,
) -> ChainSetup:
    """The chain of the paper, with Hertz–Mindlin stiffnesses from the static forces.

    Parameters
    ----------
    F0, F : float
        Bead–bead and bead–magnet static forces [N].
    bead_diameter : float
        Bead diameter [m].
    bead, magnet : Material
        Materials of the beads and of the magnets' contact face.
    p : float
        m R^2 / I.
    shear_model : {"hertz", "rough"}
        Bead–magnet shear stiffness from Mindlin, or the rough model F / lambda.
    elastic_length : float
        lambda [m] for ``shear_model="rough"``.
    Kt_S : float, optional
        Bead–magnet shear stiffness [N/m] given directly (overrides ``shear_model``).

    Examples
    --------
    >>> s = paper_setup()
    >>> round(s.eta2, 2), round(s.f0_Hz)
    (1.6, 3691)
    """
    R = 0.5 * _positive("bead diameter", bead_diameter)
    bb = hertz_identical_spheres(F0, R, bead)
    if Kt_S is not None:
        shear_model = "value"
    elif shear_model not in ("hertz", "rough"):
        raise ValueError(f"shear_model must be 'hertz' or 'rough', got {shear_model!r}")
    bm = substrate_contact(shear_model, F, R, bead, magnet, elastic_length=elastic_length, value=Kt_S)
    return ChainSetup(
        radius=R, bead=bead, p=p,
        K_N=bb.normal, K_S=bb.shear, K_T=bb.torsion,
        Kt_N=bm.normal, Kt_S=bm.shear, Kt_T=bm.torsion,
    )
