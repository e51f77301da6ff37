"""The public functions: the force on the bead (with its error and the g -> 0 limit), fields for the checks."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from ...errors import ComputationError
from .mesh import _gmsh_mesh
from .model import (
    _BEAD_D, BH_CURVES, BR_T, GAP_RANGE_REL, RATIO_RANGE, RECOIL_MU, FieldResult, ForceResult, FrohlichCurve, _Setup,
)
from .solver import _Model, _curved_mesh


def _num(name: str, v, unit: str, low: float = 0.0, strict: bool = True, high: float = math.inf) -> float:
    """``v`` as a float, or a ValueError naming ``name`` in its unit."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number [{unit}], got {v!r}") from None
    if not math.isfinite(x) or (x <= low if strict else x < low) or x > high:
        raise ValueError(f"{name} must be finite, {'>' if strict else '>='} {low:g}"
                         + (f" and <= {high:g}" if high < math.inf else "") + f" [{unit}], got {x!r}")
    return x


def _sphere_model(bead_mu_r, bead_bh):
    if bead_mu_r is not None:
        return _num("bead_mu_r", bead_mu_r, "1", 1.0)  # μ_r = 1 is no magnetic bead: F = 0
    curve = BH_CURVES.get(bead_bh) if isinstance(bead_bh, str) else bead_bh
    if not isinstance(curve, FrohlichCurve):
        raise ValueError(f"bead_bh must be one of {sorted(BH_CURVES)} or a FrohlichCurve, got {bead_bh!r}")
    _num("bead_bh.Js_T", curve.Js_T, "T"), _num("bead_bh.mu_i", curve.mu_i, "1", 1.0)
    return curve


def _check_proportions(st: _Setup, gaps=(), gap_name: str = "gap") -> None:
    """Refuse shapes the meshes are not graded for (each ratio in RATIO_RANGE) and sub-tolerance gaps."""
    ratios = ([("height", "diameter", st.H, 2 * st.R)] if st.R > 0 else []) + \
        ([("bead_diameter", "diameter", 2 * st.a, 2 * st.R)] if st.a > 0 and st.R > 0 else [])
    for n1, n2, v1, v2 in ratios:
        if not RATIO_RANGE[0] <= v1 / v2 <= RATIO_RANGE[1]:
            raise ValueError(f"{n1} / {n2} = {v1 / v2:.3g} is outside [{RATIO_RANGE[0]:g}, {RATIO_RANGE[1]:g}]")
    L = max(st.R, st.H, st.a)
    if st.reach > 1e3 * L:
        raise ValueError(f"points must lie within {1e3 * L:.3g} m (1e3 body sizes) of the origin")
    for x in gaps:  # gmsh's geometry tolerance is 1e-7 of the largest size; contact is gap = 0
        lo, hi = GAP_RANGE_REL
        if not lo * L <= x <= hi * L:
            raise ValueError(f"{gap_name} {x!r} m is outside [{lo * L:.3g}, {hi * L:.3g}] m ({lo:g} to {hi:g} "
                             "times the largest body size; gap = 0 means touching)")


def _solve_at(st: _Setup, cross_check: bool = False, keep: bool = False) -> dict:
    """Mesh, solve and measure one configuration (floats, and the seconds each step took)."""
    t = [time.perf_counter()]
    mesh = _curved_mesh(st, *_gmsh_mesh(st))
    t.append(time.perf_counter())
    model = _Model(st, *mesh, st.kelvin())
    t.append(time.perf_counter())
    A = model.solve()
    t.append(time.perf_counter())
    out = {"F": float(model.force(A)), "B": float(model.probe(A, [[0.0, st.H]])[0, 1]), "ndof": model.ndof}
    if cross_check:
        out["vw"] = float(model.virtual_work(2e-3 * min(st.g, st.a)))
    t.append(time.perf_counter())
    out.update(zip(("mesh", "assemble", "solve", "force"), np.diff(t)))
    if keep:
        out["field"] = _snapshot(model, A)
    return out


def _snapshot(model: _Model, A) -> FieldResult:
    """B and the flux function r A_φ at the vertices of the physical (non-Kelvin) elements."""
    cells = np.concatenate([e for n, e in model.elems.items() if n != "kelvin"])
    t = model.mesh.t[:, cells]
    used, tri = np.unique(t, return_inverse=True)
    x, tri = model.mesh.p[:, used].T, tri.reshape(t.shape).T
    return FieldResult(points_m=x, B_T=model.probe(A, x), ndof=model.ndof, triangles=tri,
                       B_cells_T=model.probe(A, cells=cells), psi_Wb=x[:, 0] * A[used])


def _extrapolate(gaps, values) -> tuple[float, float]:
    """Value at g = 0 of the quadratic through (gaps, values), and its change from the linear
    extrapolation through the two smallest gaps (the extrapolation's uncertainty)."""
    g, v = np.asarray(gaps), np.asarray(values)
    quad = np.polyval(np.polyfit(g, v, min(2, len(g) - 1)), 0.0)
    i = np.argsort(g)[:2]
    lin = v[i[0]] - g[i[0]] * (v[i[1]] - v[i[0]]) / (g[i[1]] - g[i[0]])
    return float(quad), float(abs(quad - lin))


def bead_force(diameter, height, *, Br_T=BR_T, recoil_mu=RECOIL_MU, bead_diameter=_BEAD_D, bead_mu_r=None,
               bead_bh="steel-440C", gap=0.0, level=1.0, contact_gaps=(20e-6, 10e-6, 5e-6),
               air_radius=None, cross_check=False, keep_field=False) -> ForceResult:
    """Static pull [N] of an axially magnetised cylinder on a steel sphere on its axis.

    Parameters
    ----------
    diameter, height : float
        The magnet's [m].
    Br_T, recoil_mu : float
        Remanence [T] and recoil relative permeability of the magnet.
    bead_diameter : float
        [m]; the paper's 5/8 inch by default.
    bead_mu_r : float, optional
        A linear sphere of this relative permeability (> 1); otherwise ``bead_bh``.
    bead_bh : str or FrohlichCurve
        The saturating curve (a name of :data:`BH_CURVES`).
    gap : float
        Face-to-sphere gap [m]; 0 = touching, the limit of ``contact_gaps`` (quadratic in g).
    level : float
        Mesh-size factor (1 default; 0.5 halves every size). The error estimate adds a solve at 2 ``level``.
    air_radius : float, optional
        Radius [m] of the air disc about the system's centre (default 1.25 x its half extent);
        the Kelvin exterior makes F independent of it up to discretisation.
    cross_check : bool
        Also the virtual-work force (``F_virtual_work_N``, extrapolated like F_N).
    keep_field : bool
        Return the finest solve's field (``field``) for export.

    Returns
    -------
    ForceResult

    Examples
    --------
    >>> r = bead_force(10e-3, 4e-3, bead_mu_r=100.0, gap=50e-6)  # doctest: +SKIP (about 1 s)
    >>> round(r.F_N, 2), r.F_error_estimate_rel < 1e-4  # doctest: +SKIP
    (11.2, True)
    """
    sphere = _sphere_model(bead_mu_r, bead_bh)
    st = _Setup(R=0.5 * _num("diameter", diameter, "m"), H=_num("height", height, "m"), Br=_num("Br_T", Br_T, "T", high=10.0),
                mu_rec=_num("recoil_mu", recoil_mu, "1", 1.0, strict=False),
                a=0.5 * _num("bead_diameter", bead_diameter, "m"), sphere=sphere, level=_num("level", level, "1"),
                R0=0.0 if air_radius is None else _num("air_radius", air_radius, "m"))
    g = _num("gap", gap, "m", strict=False)
    gaps = (g,) if g > 0 else tuple(_num("contact_gaps", x, "m") for x in contact_gaps)
    if g == 0 and (len(gaps) < 3 or len(set(gaps)) != len(gaps)):
        raise ValueError(f"contact_gaps needs >= 3 distinct gaps [m], got {contact_gaps!r}")
    _check_proportions(st, gaps, "gap" if g > 0 else "contact_gaps")
    t0 = time.perf_counter()
    fine = [_solve_at(replace(st, g=x), cross_check, keep_field and x == min(gaps)) for x in gaps]
    coarse = [_solve_at(replace(st, g=x, level=2 * st.level)) for x in gaps]
    pick = (lambda k, runs: runs[0][k]) if g > 0 else (lambda k, runs: _extrapolate(gaps, [r[k] for r in runs])[0])
    F, Fc, B = pick("F", fine), pick("F", coarse), pick("B", fine)
    extra = 0.0 if g > 0 else _extrapolate(gaps, [r["F"] for r in fine])[1]
    if not (math.isfinite(F) and abs(F) > 0):
        raise ComputationError(f"the computed force is {F!r} N")
    timings = {k: float(sum(r[k] for r in fine + coarse)) for k in ("mesh", "assemble", "solve", "force")}
    timings["total"] = time.perf_counter() - t0
    kind = f"linear mu_r = {sphere:g}" if isinstance(sphere, float) else \
        f"Frohlich B-H (Js = {sphere.Js_T:g} T, mu_i = {sphere.mu_i:g})"
    method = ("axisymmetric A_phi FEM (isoparametric P2, Kelvin exterior), volume Maxwell stress; sphere "
              + kind + ("" if g > 0 else f"; g -> 0 from gaps {', '.join(f'{x * 1e6:g}' for x in gaps)} um"))
    return ForceResult(F_N=F, F_error_estimate_rel=(abs(F - Fc) / 3 + extra) / abs(F), gap_um=float(f"{g * 1e6:.12g}"),
                       B_face_center_T=B, method=method, ndof=max(r["ndof"] for r in fine), timings_s=timings,
                       F_virtual_work_N=pick("vw", fine) if cross_check else None,
                       gaps_solved_um=tuple(x * 1e6 for x in gaps), F_at_gaps_N=tuple(r["F"] for r in fine),
                       field=next((r["field"] for r in fine if "field" in r), None))


def _points(points) -> np.ndarray:
    x = np.atleast_2d(np.asarray(points, dtype=float))
    if x.ndim != 2 or x.shape[1] != 2 or not np.all(np.isfinite(x)) or np.any(x[:, 0] < 0):
        raise ValueError("points must be finite (r, z) pairs [m] with r >= 0, shape (n, 2)")
    return x


def magnet_field(diameter, height, points, *, Br_T=BR_T, recoil_mu=RECOIL_MU, level=1.0) -> FieldResult:
    """B [T] of the bare magnet (no bead) at ``points`` (n, 2) = (r, z) [m], z = 0 at its base.

    The mesh is refined around the (first 40) points: pointwise B of P2 elements is only O(h²).
    """
    x = _points(points)
    st = _Setup(R=0.5 * _num("diameter", diameter, "m"), H=_num("height", height, "m"), Br=_num("Br_T", Br_T, "T", high=10.0),
                mu_rec=_num("recoil_mu", recoil_mu, "1", 1.0, strict=False), level=_num("level", level, "1"),
                reach=float(np.hypot(x[:, 0], x[:, 1]).max()), probes=tuple(map(tuple, x[:40])))
    _check_proportions(st)
    model = _Model(st, *_curved_mesh(st, *_gmsh_mesh(st)), st.kelvin())
    return FieldResult(points_m=x, B_T=model.probe(model.solve(), x), ndof=model.ndof)


def sphere_in_uniform_field(bead_diameter, mu_r, B0_T, points, *, level=1.0) -> FieldResult:
    """Total B [T] about a linear sphere in the uniform axial field B0, at ``points`` (r, z) from its centre [m]."""
    x, a = _points(points), 0.5 * _num("bead_diameter", bead_diameter, "m")
    st = _Setup(a=a, sphere=_num("mu_r", mu_r, "1", 1.0), B0=_num("B0_T", B0_T, "T"), level=_num("level", level, "1"),
                reach=float(np.hypot(x[:, 0], x[:, 1]).max()) + a, probes=tuple((r, z + a) for r, z in x[:40]))
    _check_proportions(st)
    model = _Model(st, *_curved_mesh(st, *_gmsh_mesh(st)), st.kelvin())
    B = model.probe(model.solve(), x + [0.0, a])
    B[:, 1] += st.B0
    return FieldResult(points_m=x, B_T=B, ndof=model.ndof)
