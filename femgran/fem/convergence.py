"""Error against run time: a ladder of element orders and mesh sizes for one magnet.

Each level is meshed anew with gmsh (uniform refinement would not move new
nodes onto the curved surface), assembled and solved; frequencies are tracked
by mode kind (first flexural, first torsional, first axial). Errors are
estimated against a Richardson extrapolation of the three finest P2 levels
and, for torsion, against the exact value (2m - 1) c_T / (4H).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from .analytic import torsional_frequencies
from .magnet import MagnetSpec, build_magnet
from .modes import solve_modes

__all__ = ["ConvergenceLevel", "ConvergenceStudy", "convergence_study", "richardson"]

TRACKED = ("flexural", "torsional", "axial")


@dataclass(frozen=True)
class ConvergenceLevel:
    """One rung of the ladder.

    Attributes
    ----------
    element_order : int
    mesh_size : float
        [m].
    ndof : int
    wall_s : dict
        ``mesh``, ``assemble``, ``solve`` and ``total`` [s].
    f_Hz : dict of str to float
        First flexural / torsional / axial frequency (NaN-free: missing kinds are absent).
    """

    element_order: int
    mesh_size: float
    ndof: int
    wall_s: dict
    f_Hz: dict


@dataclass(frozen=True)
class ConvergenceStudy:
    """The ladder with its reference values and error estimates.

    Attributes
    ----------
    levels : list of ConvergenceLevel
    reference_Hz : dict of str to float
        Richardson-extrapolated frequency per tracked kind (from P2).
    rate : dict of str to float
        Observed convergence order p of the frequency in h (from P2).
    exact_Hz : dict of str to float
        Exact values where they exist (torsion).
    """

    levels: list
    reference_Hz: dict
    rate: dict
    exact_Hz: dict

    def error(self, level: ConvergenceLevel, kind: str, against: str = "reference") -> float:
        """Relative error of a level's frequency of ``kind`` against the reference or the exact value."""
        ref = (self.reference_Hz if against == "reference" else self.exact_Hz)[kind]
        return abs(level.f_Hz[kind] / ref - 1.0)


def richardson(h: np.ndarray, f: np.ndarray) -> tuple[float, float]:
    """Extrapolate f(h) = f0 + C h^p from three levels; returns (f0, p).

    The rate comes from the last three levels by solving
    (f1 - f2) / (f2 - f3) = (h1^p - h2^p) / (h2^p - h3^p) for p (bisection);
    when the differences do not decrease monotonically p is taken as 2.
    """
    h = np.asarray(h, dtype=float)[-3:]
    f = np.asarray(f, dtype=float)[-3:]
    d1, d2 = f[0] - f[1], f[1] - f[2]
    p = 2.0
    if d1 != 0 and d2 != 0 and d1 * d2 > 0 and abs(d2) < abs(d1):
        ratio = d1 / d2

        def g(q):
            return (h[0] ** q - h[1] ** q) / (h[1] ** q - h[2] ** q) - ratio

        lo, hi = 0.05, 12.0
        if g(lo) * g(hi) < 0:
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                if g(lo) * g(mid) <= 0:
                    hi = mid
                else:
                    lo = mid
            p = 0.5 * (lo + hi)
    C = d2 / (h[1] ** p - h[2] ** p)
    return float(f[2] - C * h[2] ** p), float(p)


def convergence_study(spec: MagnetSpec, *, orders=(1, 2), factors=(2.0, 1.5, 1.0, 0.75, 0.56),
                      n_modes: int = 8, progress: bool = True) -> ConvergenceStudy:
    """Run the ladder: every element order x mesh size ``factor * default size``.

    Parameters
    ----------
    spec : MagnetSpec
        The magnet (its mesh size, if set, is the factor-1 size).
    orders : tuple of int
    factors : tuple of float
        Mesh-size multipliers, coarse to fine.
    n_modes : int
        Modes per solve (enough to contain the first torsional and axial modes).
    progress : bool
        Show a progress bar (tqdm) on stderr.
    """
    from tqdm import tqdm

    h0 = spec.cylinder().mesh_size
    jobs = [(o, fac) for o in orders for fac in factors]
    levels = []
    for order, fac in tqdm(jobs, desc="convergence", disable=not progress, leave=False):
        s = replace(spec, element_order=order, mesh_size=h0 * fac)
        t0 = time.perf_counter()
        model, wall = build_magnet(s, cache=False)
        t = time.perf_counter()
        modes = solve_modes(model, n_modes)
        wall = dict(wall, solve=time.perf_counter() - t)
        wall["total"] = time.perf_counter() - t0
        f = {}
        for kind in TRACKED:
            try:
                f[kind] = float(modes.frequencies[modes.first(kind)])
            except ValueError:
                pass
        levels.append(ConvergenceLevel(order, h0 * fac, model.ndof, wall, f))
    p2 = [lv for lv in levels if lv.element_order == max(orders)]
    ref, rate = {}, {}
    for kind in TRACKED:
        pts = [(lv.mesh_size, lv.f_Hz[kind]) for lv in p2 if kind in lv.f_Hz]
        if len(pts) >= 3:
            ref[kind], rate[kind] = richardson(*zip(*pts))
    exact = {"torsional": float(torsional_frequencies(spec.height, spec.material, 1)[0])} \
        if spec.support == "clamped" else {}
    return ConvergenceStudy(levels, ref, rate, exact)
