"""Substrate stiffness seen by a bead: the contact spring in series with the magnet's compliance.

K_eff(omega) = (1 / K_contact + C_magnet(omega))^-1 per interface direction (shear
x and z, normal y, twist about y). Near a magnet resonance C changes sign and
so can K_eff: it is reported as it is, never clipped. This module is the one
place where a contact meets a magnet's compliance: static (:func:`chain_on_magnet`),
dynamic by mode acceleration (:func:`dynamic_substrate`) and through a reduced
magnet (:func:`reduced_substrate`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import UnstableCellError
from ..fem.compliance import InterfaceCompliance
from ..fem.reduction import ReducedMagnet
from ..lattice import ChainSetup, ContactStiffness, SubstrateStiffness, bead_chain_cell, lowest_k0_Hz

__all__ = ["series_stiffness", "series_substrate", "EffectiveSubstrate", "effective_substrate_stiffness",
           "effective_setup", "chain_on_magnet", "dynamic_substrate", "reduced_substrate",
           "axisymmetric_compliance", "self_consistent_edge_Hz"]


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
    UnstableCellError
        If an effective stiffness is negative (the rigid-substrate lattice is then
        unstable; use the frequency-dependent complex-band route instead).
    """
    if not eff.stable:
        raise UnstableCellError(
            f"negative effective substrate stiffness (K_S {eff.Kt_S_eff:.3g}, K_N {eff.Kt_N_eff:.3g}, "
            f"K_T {eff.Kt_T_eff:.3g}): above a magnet resonance"
        )
    return replace(setup, Kt_S=eff.Kt_S_eff, Kt_N=eff.Kt_N_eff, Kt_T=eff.Kt_T_eff)


def axisymmetric_compliance(C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lateral, axial, twist) of 4x4 compliances [..., 4, 4]: lateral is the mean of x and z.

    The magnet is axisymmetric; its mesh is not quite, and the mean keeps x and z equal.
    """
    C = np.asarray(C)
    return 0.5 * (C[..., 0, 0] + C[..., 2, 2]), C[..., 1, 1], C[..., 3, 3]


def chain_on_magnet(setup: ChainSetup, contact: ContactStiffness,
                    compliance: InterfaceCompliance) -> tuple[EffectiveSubstrate, ChainSetup]:
    """A contact in series with a magnet's static compliance, and the chain on it.

    Raises like :func:`effective_setup` (a negative effective stiffness).
    """
    lat, ax, tw = axisymmetric_compliance(compliance.matrix)
    eff = effective_substrate_stiffness(contact.shear, contact.normal, contact.torsion, lat, ax, tw)
    return eff, effective_setup(setup, eff)


def dynamic_substrate(setup: ChainSetup, compliance: InterfaceCompliance, f_grid=None, loss_factor: float = 0.0):
    """f -> SubstrateStiffness: the setup's contact springs in series with a magnet's C(f).

    C(f) is the mode-acceleration dynamic compliance of ``compliance``, taken
    axisymmetric (:func:`axisymmetric_compliance`). With ``f_grid`` it is evaluated
    once, vectorised, on those frequencies; other frequencies are computed on demand.
    The result is what :func:`femgran.lattice.complex_bands` and
    :func:`femgran.lattice.finite_chain_spectrum` take as ``substrate``. ``loss_factor``:
    the magnet's modal loss (complex stiffnesses: for finite-chain spectra, not for the
    lossless complex bands).
    """

    def springs(f):
        lat, ax, tw = axisymmetric_compliance(compliance.dynamic(f, loss_factor))
        if loss_factor > 0:  # complex: every contact stiffness > 0 here, so (1/K + C)^-1 directly
            ks, kn, kt = (1.0 / (1.0 / k + c) if k > 0 else 0.0 * c
                          for k, c in ((setup.Kt_S, lat), (setup.Kt_N, ax), (setup.Kt_T, tw)))
        else:
            ks, kn, kt = (series_stiffness(setup.Kt_S, lat), series_stiffness(setup.Kt_N, ax),
                          series_stiffness(setup.Kt_T, tw))
        return [SubstrateStiffness.isotropic(a, b, c) for a, b, c in zip(np.atleast_1d(ks), np.atleast_1d(kn),
                                                                          np.atleast_1d(kt))]

    table = {}
    if f_grid is not None:
        f = np.unique(np.asarray(f_grid, dtype=float))
        table = dict(zip(f.tolist(), springs(f)))

    def stiffness(f_Hz: float) -> SubstrateStiffness:
        hit = table.get(float(f_Hz))
        return hit if hit is not None else springs([f_Hz])[0]

    return stiffness


def series_substrate(contact: np.ndarray, compliance: np.ndarray) -> SubstrateStiffness:
    """(K̃^-1 + C)^-1 for a diagonal contact K̃ (4,) and a full 4 x 4 compliance C.

    Written K̃ (I + C K̃)^-1, so a zero contact stiffness (a free direction) needs no
    inverse.
    """
    K = np.diag(np.asarray(contact, dtype=float))
    try:
        S = K @ np.linalg.inv(np.eye(4) + np.asarray(compliance) @ K)
    except np.linalg.LinAlgError:
        raise UnstableCellError("the contact and the magnet in series have an infinite stiffness") from None
    return SubstrateStiffness(0.5 * (S + S.T))


def reduced_substrate(setup: ChainSetup, magnet: ReducedMagnet):
    """f -> SubstrateStiffness of the contact in series with a reduced magnet's full 4 x 4 flexibility.

    The frequency-dependent substrate that the coupled cell
    (:func:`femgran.coupling.cells.coupled_cell`) is, once its magnet DOFs are
    condensed: route 2 on the same magnet as route 1.
    """
    kt = np.array([setup.Kt_S, setup.Kt_N, setup.Kt_S, setup.Kt_T])
    return lambda f_Hz: series_substrate(kt, magnet.flexibility_matrix(f_Hz))


def self_consistent_edge_Hz(setup: ChainSetup, substrate, f_max_Hz: float, n_scan: int = 400) -> float:
    """The lower sagittal gap edge with a frequency-dependent substrate, solved self-consistently.

    The k = 0 edge f solves f = f_0(K_eff(f)), where f_0(K) is the lowest sagittal
    k = 0 frequency of the rigid-substrate chain with substrate stiffness K and
    ``substrate(f) -> SubstrateStiffness`` is e.g. :func:`dynamic_substrate` (the
    contact in series with a magnet's full dynamic compliance). The lowest root on
    (0, ``f_max_Hz``] is bracketed on a scan of ``n_scan`` points (a sign change where
    K_eff has a pole is not a root and is skipped) and refined by Brent's method.
    This is route 2 to the edge; the coupled cell (:func:`~femgran.coupling.coupled_cell`)
    is route 1.

    Raises
    ------
    ValueError
        If no root lies below ``f_max_Hz``.
    """
    from scipy.optimize import brentq

    if not (math.isfinite(f_max_Hz) and f_max_Hz > 0):
        raise ValueError(f"f_max_Hz must be > 0, got {f_max_Hz!r}")
    cell = bead_chain_cell(setup)

    def g(f):
        return lowest_k0_Hz(cell, "sagittal", substrate(f)) - f

    f = np.linspace(f_max_Hz / n_scan, f_max_Hz, n_scan)
    vals = np.array([g(x) for x in f])
    for i in np.flatnonzero(np.sign(vals[:-1]) != np.sign(vals[1:])):
        root = brentq(g, f[i], f[i + 1], xtol=1e-9, rtol=1e-13)
        if abs(g(root)) <= 1e-6 * root:  # a true root, not a pole of K_eff
            return float(root)
    raise ValueError(f"no self-consistent lower edge below {f_max_Hz:g} Hz")
