"""Substrate stiffness seen by a bead: the contact spring in series with the magnet's compliance.

K_eff(omega) = (1 / K_contact + C_magnet(omega))^-1 per interface direction (shear
x and z, normal y, twist about y). Near a magnet resonance C changes sign and
so can K_eff: it is reported as it is, never clipped. Pure functions: the
compliance comes in as numbers (from :mod:`femgran.fem.compliance` or a user).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .contact import ChainSetup

__all__ = ["series_stiffness", "EffectiveSubstrate", "effective_substrate_stiffness", "effective_setup",
           "chain_on_magnet", "dynamic_substrate"]


def series_stiffness(K_contact, compliance):
    """(1 / K_contact + C)^-1, elementwise; K_contact = 0 gives 0, K_contact = inf gives 1/C.

    Parameters
    ----------
    K_contact : float or ndarray
        Contact stiffness (>= 0) [N/m or N m/rad].
    compliance : float or ndarray
        Magnet compliance [m/N or rad/(N m)] (any sign: dynamic values may be negative).

    Raises
    ------
    ValueError
        If the series compliance is exactly zero (an infinitely stiff spring on an
        infinitely stiff magnet), or inputs are not finite where required.
    """
    K = np.asarray(K_contact, dtype=float)
    C = np.asarray(compliance, dtype=float)
    if np.any(K < 0) or np.any(np.isnan(K)):
        raise ValueError("contact stiffness must be >= 0")
    if not np.all(np.isfinite(C)):
        raise ValueError("magnet compliance must be finite")
    with np.errstate(divide="ignore"):
        total = np.where(K > 0, 1.0 / np.where(K > 0, K, 1.0), np.inf) + C
    if np.any(total == 0):
        raise ValueError("series compliance is zero: infinite substrate stiffness")
    out = np.where(np.isinf(total), 0.0, 1.0 / np.where(np.isinf(total), 1.0, total))
    return out if out.ndim else float(out)


@dataclass(frozen=True)
class EffectiveSubstrate:
    """Contact, magnet and effective substrate stiffnesses (SI).

    Attributes
    ----------
    Kt_S_contact, Kt_N_contact, Kt_T_contact : float
        Contact stiffnesses (shear, normal [N/m]; twist [N m/rad]).
    C_lat, C_ax, C_tw : float
        Magnet compliances (lateral, axial [m/N]; twist [rad/(N m)]).
    Kt_S_eff, Kt_N_eff, Kt_T_eff : float
        In series; may be negative above a magnet resonance (dynamic values).
    """

    Kt_S_contact: float
    Kt_N_contact: float
    Kt_T_contact: float
    C_lat: float
    C_ax: float
    C_tw: float
    Kt_S_eff: float
    Kt_N_eff: float
    Kt_T_eff: float

    @property
    def stable(self) -> bool:
        """True when all effective stiffnesses are >= 0."""
        return min(self.Kt_S_eff, self.Kt_N_eff, self.Kt_T_eff) >= 0


def effective_substrate_stiffness(Kt_S: float, Kt_N: float, Kt_T: float,
                                  C_lat: float, C_ax: float, C_tw: float) -> EffectiveSubstrate:
    """The three effective substrate stiffnesses from contact stiffnesses and magnet compliances."""
    return EffectiveSubstrate(
        Kt_S_contact=float(Kt_S), Kt_N_contact=float(Kt_N), Kt_T_contact=float(Kt_T),
        C_lat=float(C_lat), C_ax=float(C_ax), C_tw=float(C_tw),
        Kt_S_eff=series_stiffness(Kt_S, C_lat), Kt_N_eff=series_stiffness(Kt_N, C_ax),
        Kt_T_eff=series_stiffness(Kt_T, C_tw),
    )


def effective_setup(setup: ChainSetup, eff: EffectiveSubstrate) -> ChainSetup:
    """The chain with its substrate stiffnesses replaced by the effective ones.

    Raises
    ------
    ValueError
        If an effective stiffness is negative (the rigid-substrate lattice is then
        unstable; use the frequency-dependent complex-band route instead).
    """
    if not eff.stable:
        raise ValueError(
            f"negative effective substrate stiffness (K_S {eff.Kt_S_eff:.3g}, K_N {eff.Kt_N_eff:.3g}, "
            f"K_T {eff.Kt_T_eff:.3g}): above a magnet resonance"
        )
    return replace(setup, Kt_S=eff.Kt_S_eff, Kt_N=eff.Kt_N_eff, Kt_T=eff.Kt_T_eff)


def chain_on_magnet(setup: ChainSetup, Kt_S: float, Kt_N: float, Kt_T: float,
                    compliance: dict) -> tuple[EffectiveSubstrate, ChainSetup]:
    """A contact (Kt_S, Kt_N, Kt_T) in series with a magnet's static compliances, and the chain on it.

    ``compliance``: ``{"lateral_m_per_N", "axial_m_per_N", "twist_rad_per_Nm"}`` (as
    ``InterfaceCompliance.diagonal`` returns). Raises like :func:`effective_setup`.
    """
    eff = effective_substrate_stiffness(Kt_S, Kt_N, Kt_T, compliance["lateral_m_per_N"],
                                        compliance["axial_m_per_N"], compliance["twist_rad_per_Nm"])
    return eff, effective_setup(setup, eff)


def dynamic_substrate(setup: ChainSetup, flexibility):
    """f -> (Kt_Sx, Kt_N, Kt_Sz, Kt_T): the setup's contact springs in series with a magnet.

    ``flexibility(f_Hz)`` returns the magnet's interface compliances (x, y, z, twist) at f;
    the result is what :func:`femgran.lattice.complex_bands` and
    :func:`femgran.chain.finite_chain_spectrum` take as ``substrate``.
    """

    def stiffness(f):
        cx, cy, cz, ct = flexibility(f)
        return (series_stiffness(setup.Kt_S, cx), series_stiffness(setup.Kt_N, cy),
                series_stiffness(setup.Kt_S, cz), series_stiffness(setup.Kt_T, ct))

    return stiffness
