"""The static force each scene magnet puts on its bead, and the magnet size the paper's numbers imply.

A magnet's bead-magnet force F sets its contact stiffnesses (Hertz K̃ ∝ F^(1/3),
rough K̃_S ∝ F). ``[[magnets]] F_N`` is a number, ``"magnetic"`` (the pull computed
by :func:`femgran.fem.magnetostatics.bead_force` from the magnet's geometry and
remanence, on a saturating 440C sphere touching its top face), or absent
([contacts] F_N). Forces are the force table's entries, cached like the FEM solves.

:func:`paper_magnet` gives a second equation for the unknown diameter: along the
contour f_flex1(D, H) = 3.4 kHz of the study's (D, H) map, the D where the pull is
the paper's 10 N (if any D of the map gives it; else the range of F along the contour).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import paper
from .._cache import ResultCache
from ..fem.magnetostatics import force_table
from .scene import MagnetEntry, Scene

__all__ = ["FORCE_LEVEL", "MAP_FORCE_LEVEL", "MagnetForce", "ArrayForces", "PaperMagnet", "magnet_force",
           "array_forces", "force_of", "bead_bead_force_of", "paper_magnet", "paper_magnet_on_contour"]

#: Mesh level of the scene magnets' forces (F to ~2e-5) and of the map's (2x coarser: ~1e-4).
FORCE_LEVEL = 1.0
MAP_FORCE_LEVEL = 2.0


@dataclass(frozen=True)
class MagnetForce:
    """The pull of one magnet on its bead at contact [N], with its estimated relative error."""

    F_N: float
    F_error_estimate_rel: float
    B_face_center_T: float


def magnet_force(D_mm, H_mm, Br_T, bead_diameter_mm, *, level=FORCE_LEVEL, cache=None) -> MagnetForce:
    """The pull at contact of a D x H magnet [mm] of remanence Br_T on a 440C bead.

    One entry of :func:`femgran.fem.magnetostatics.force_table`, so it shares that
    table's cache entries (and their claims with concurrent runs).
    """
    t = force_table([D_mm * 1e-3], [H_mm * 1e-3], Br_T=Br_T, bead_diameter=bead_diameter_mm * 1e-3, gap=0.0,
                    level=level, workers=1, cache=cache if cache is not None else ResultCache(), progress=False)
    return MagnetForce(float(t.F_N[0, 0]), float(t.F_error_estimate_rel[0, 0]), float(t.B_face_center_T[0, 0]))


@dataclass(frozen=True)
class ArrayForces:
    """F (middle bead onto its magnet) and F0 (middle contact, > 0 attracting) of a chain on a magnet array [N]."""

    F_N: float
    F_error_estimate_rel: float
    F0_N: float
    F0_error_estimate_rel: float
    polarity: str
    beads: int


def array_forces(D_mm, H_mm, Br_T, bead_diameter_mm, polarity: str, beads: int, *, level=FORCE_LEVEL,
                 cache=None) -> ArrayForces:
    """F and F0 of ``beads`` beads on as many D x H magnets [mm] of remanence Br_T, of ``polarity``.

    One entry of :func:`femgran.fem.magnetostatics.array_table.array_force_table` (cached, shared with
    ``femgran array-force-table``).
    """
    from ..fem.magnetostatics.array_table import array_force_table

    t = array_force_table([D_mm * 1e-3], [H_mm * 1e-3], polarities=(polarity,), beads=int(beads), Br_T=Br_T,
                          bead_diameter=bead_diameter_mm * 1e-3, gap=0.0, level=level, workers=1,
                          cache=cache if cache is not None else ResultCache(), progress=False)
    return ArrayForces(float(t.F_N[0, 0, 0]), float(t.F_error_estimate_rel[0, 0, 0]), float(t.F0_N[0, 0, 0]),
                       float(t.F0_error_estimate_rel[0, 0, 0]), polarity, int(beads))


def force_of(scene: Scene, m: MagnetEntry, computed) -> float:
    """The force [N] the study uses for magnet ``m``: its F_N, the computed pull (a :class:`MagnetForce`, or
    the :class:`ArrayForces` of ``"magnetic-array"``), or [contacts] F_N."""
    if m.F_N in ("magnetic", "magnetic-array"):
        if computed is None:
            raise ValueError(f"magnet {m.name}: F_N = {m.F_N!r} but no force was computed")
        return computed.F_N
    return float(m.F_N) if m.F_N is not None else scene.contacts.F_N


def bead_bead_force_of(scene: Scene, m: MagnetEntry, computed) -> float:
    """The bead-bead force F0 [N] of the chain on magnet ``m``: the array's (``"magnetic-array"``), else
    [contacts] F0_N. A repulsive or vanishing magnetic F0 is a :class:`~femgran.errors.ComputationError`:
    the chain would not hold together without an external compression the scene does not give."""
    from ..errors import ComputationError

    if m.F_N != "magnetic-array":
        return scene.contacts.F0_N
    if computed is None:
        raise ValueError(f"magnet {m.name}: F_N = 'magnetic-array' but no force was computed")
    if not computed.F0_N > 0:
        raise ComputationError(f"magnet {m.name}: the {computed.beads} beads over {computed.polarity} magnets "
                               f"{'repel' if computed.F0_N < 0 else 'exert no force on each other'} "
                               f"(F0 = {computed.F0_N:.3g} N): no contact holds them; give [contacts] F0_N "
                               "and F_N = \"magnetic\", or the other polarity")
    return computed.F0_N


@dataclass(frozen=True, eq=False)
class PaperMagnet:
    """Along the map's contour f_flex1 = ``f_target_Hz``: H(D), the pull F(D), and the D giving ``F_target_N``.

    ``D_mm``/``H_mm``/``F_N``: the map's diameters with the contour's height (NaN-free:
    diameters whose column does not cross the contour are left out). ``D_at_target_mm``
    and ``H_at_target_mm`` are None when no D of the map gives ``F_target_N``.
    """

    f_target_Hz: float
    F_target_N: float
    D_mm: np.ndarray
    H_mm: np.ndarray
    F_N: np.ndarray
    D_at_target_mm: float | None
    H_at_target_mm: float | None


def _contour_height(H_mm: np.ndarray, f1: np.ndarray, target: float) -> float | None:
    """The H where f_flex1(H) crosses ``target`` (f falls with H; log-log interpolation), or None."""
    lf, lh = np.log(f1), np.log(H_mm)
    for j in range(len(H_mm) - 1):
        a, b = lf[j] - np.log(target), lf[j + 1] - np.log(target)
        if a == 0:
            return float(H_mm[j])
        if a * b < 0:
            return float(np.exp(lh[j] + (lh[j + 1] - lh[j]) * a / (a - b)))
    return None


def paper_magnet(hmap, scene: Scene, cache=None, f_target_Hz: float = paper.TALL_FLEX1_HZ,
                 F_target_N: float = paper.F_N) -> PaperMagnet:
    """The (D, H) with both f_flex1 = 3.4 kHz and F = 10 N, from the map (a HypothesisMap) and forces."""
    D_list, H_list = [], []
    for i, D in enumerate(hmap.D_mm):
        H = _contour_height(np.asarray(hmap.H_mm, float), np.asarray(hmap.f_flex1_Hz[i], float), f_target_Hz)
        if H is not None:
            D_list.append(float(D))
            H_list.append(H)
    return paper_magnet_on_contour(D_list, H_list, scene, cache, f_target_Hz, F_target_N)


def paper_magnet_on_contour(D_mm, H_mm, scene: Scene, cache=None, f_target_Hz: float = paper.TALL_FLEX1_HZ,
                            F_target_N: float = paper.F_N) -> PaperMagnet:
    """The pull along a contour f_flex1 = ``f_target_Hz`` given as (D, H) [mm] pairs (ascending D), and the D
    where it is ``F_target_N`` (the study's D sweep of calibrated magnets is that contour exactly)."""
    Br = scene.magnets[0].Br_T if scene.magnets else 1.37
    H_list = [round(float(h), 3) for h in H_mm]  # a stable cache key
    F_list = [magnet_force(float(d), h, Br, scene.beads.diameter_mm, level=MAP_FORCE_LEVEL, cache=cache).F_N
              for d, h in zip(D_mm, H_list)]
    D, H, F = (np.array(x, dtype=float) for x in (list(D_mm), H_list, F_list))
    D_t = H_t = None
    for j in range(len(D) - 1):
        a, b = F[j] - F_target_N, F[j + 1] - F_target_N
        if a * b <= 0 and a != b:
            t = a / (a - b)
            D_t = float(D[j] + t * (D[j + 1] - D[j]))
            H_t = float(np.exp(np.log(H[j]) + t * (np.log(H[j + 1]) - np.log(H[j]))))
            break
    return PaperMagnet(f_target_Hz, F_target_N, D, H, F, D_t, H_t)
