"""Isotropic linear-elastic materials (SI units).

A :class:`Material` is a small frozen dataclass validated on construction, so
every function downstream can rely on finite, physical values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Material", "STEEL_440C", "NDFEB", "PRESETS", "lame_parameters"]


def _check_finite(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


@dataclass(frozen=True)
class Material:
    """Isotropic elastic material.

    Parameters
    ----------
    E : float
        Young's modulus [Pa], > 0.
    nu : float
        Poisson's ratio [-], in the open interval (-1, 0.5).
    rho : float
        Mass density [kg/m^3], > 0.
    name : str, optional
        Label used in tables and provenance files.

    Examples
    --------
    >>> Material(E=200e9, nu=0.3, rho=7650.0).shear_modulus
    76923076923.07692
    """

    E: float
    nu: float
    rho: float
    name: str = "custom"

    def __post_init__(self) -> None:
        E = _check_finite("E", self.E)
        nu = _check_finite("nu", self.nu)
        rho = _check_finite("rho", self.rho)
        if E <= 0:
            raise ValueError(f"E (Young's modulus) must be > 0 Pa, got {E!r}")
        if not -1.0 < nu < 0.5:
            raise ValueError(f"nu (Poisson's ratio) must lie in (-1, 0.5), got {nu!r}")
        if rho <= 0:
            raise ValueError(f"rho (density) must be > 0 kg/m^3, got {rho!r}")
        object.__setattr__(self, "E", E)
        object.__setattr__(self, "nu", nu)
        object.__setattr__(self, "rho", rho)

    @property
    def shear_modulus(self) -> float:
        """Shear modulus G = E / (2 (1 + nu)) [Pa]."""
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def shear_wave_speed(self) -> float:
        """Shear (torsional) wave speed c_T = sqrt(G / rho) [m/s]."""
        return math.sqrt(self.shear_modulus / self.rho)

    def replace(self, **changes: float) -> "Material":
        """Return a copy with some fields changed (validated again)."""
        fields = {"E": self.E, "nu": self.nu, "rho": self.rho, "name": self.name}
        fields.update(changes)
        return Material(**fields)


def lame_parameters(E: float, nu: float) -> tuple[float, float]:
    """Lamé parameters (lambda, mu) [Pa] from Young's modulus E [Pa] and Poisson's ratio nu.

    lambda = E nu / ((1 + nu)(1 - 2 nu)), mu = E / (2 (1 + nu)).
    """
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    mu = E / (2.0 * (1.0 + nu))
    return lam, mu


#: Stainless steel 440C beads of the paper (rho 7650 kg/m^3, E 200 GPa, nu 0.3).
STEEL_440C = Material(E=200e9, nu=0.3, rho=7650.0, name="steel-440C")
#: Sintered NdFeB magnets of the paper (rho 7600 kg/m^3, E 160 GPa, nu 0.24).
NDFEB = Material(E=160e9, nu=0.24, rho=7600.0, name="NdFeB")

PRESETS = {m.name: m for m in (STEEL_440C, NDFEB)}
