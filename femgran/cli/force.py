"""``femgran force``: the static pull of an axially magnetised cylinder on the bead on its axis (DESIGN §10);
``femgran force-table``: that pull over magnet diameters x heights, each entry cached."""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np

from .. import paper
from .._cache import ResultCache
from .._io import atomic_write_mesh, provenance, write_csv, write_json
from ..fem.magnetostatics import BH_CURVES, BR_T, RECOIL_MU, bead_force, force_table
from ..fem.magnetostatics.table import GAP_RANGE_REL, RATIO_RANGE, check_table_inputs, entries_to_compute, entry_cost
from ..limits import FORCE_LEVEL_MAX, FORCE_LEVEL_MIN
from ..report.plots import save_figure
from . import json_output
from ._options import add_common, option, require, size_guard

__all__ = ["register", "cmd_force", "cmd_force_table", "KEYS", "TABLE_KEYS", "FORCE_TABLE_COLUMNS",
           "FORCE_TABLE_UNITS"]

#: The JSON keys of ``femgran force --json`` (a contract: DESIGN §9; defined in :mod:`.json_output`).
KEYS = json_output.keys("force")
#: The JSON keys of ``femgran force-table --json``.
TABLE_KEYS = json_output.keys("force-table")
FORCE_TABLE_COLUMNS = ["D_mm", "H_mm", "F_N", "F_error_estimate_rel", "B_face_center_T"]
FORCE_TABLE_UNITS = {"D_mm": "mm", "H_mm": "mm", "F_N": "N", "F_error_estimate_rel": "1", "B_face_center_T": "T"}


def register(sub) -> None:
    """Add ``force`` and ``force-table`` to the ``femgran`` subparsers."""
    p = sub.add_parser("force", help="static pull of a magnet on the bead on its axis (axisymmetric magnetostatic FEM)")
    p.add_argument("--diameter-mm", type=float, required=True, help="magnet diameter [mm]")
    p.add_argument("--height-mm", type=float, required=True, help="magnet height [mm]")
    _add_force_options(p)
    add_common(p)
    p.set_defaults(func=cmd_force)

    what = "the magnet's pull on the bead over diameters x heights (cached entries; needs --out DIR)"
    p = sub.add_parser("force-table", help=what, description=what + ": the table, its figure and provenance go there.")
    p.add_argument("--diameters-mm", type=float, nargs="+", required=True, help="magnet diameters [mm]")
    p.add_argument("--heights-mm", type=float, nargs="+", required=True, help="magnet heights [mm]")
    _add_force_options(p)
    p.add_argument("--level", type=float, default=1.0,
                   help="mesh-size factor (%(default)s; 2 doubles every mesh size: faster, ~10x the error)")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: CPU count)")
    p.add_argument("--no-cache", action="store_true", help="compute every entry (neither read nor store the cache)")
    add_common(p)
    p.set_defaults(func=cmd_force_table)


def add_magnet_bead_options(p, beads: str = "bead", unless: str = "--bead-mu-r"):
    """--Br-T, --recoil-mu, --bead-diameter-mm and the exclusive --bead-mu-r | --bead-bh: every magnetostatic
    command's; returns the exclusive group (``array-force`` adds its custom curve to it)."""
    p.add_argument("--Br-T", type=float, default=BR_T, help="remanence [T] (%(default)s)")
    p.add_argument("--recoil-mu", type=float, default=RECOIL_MU, help="recoil relative permeability (%(default)s)")
    p.add_argument("--bead-diameter-mm", type=float, default=paper.BEAD_DIAMETER_M * 1e3,
                   help="bead diameter [mm] (%(default)s)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--bead-mu-r", type=float, default=None, help=f"a linear {beads} of this relative permeability (> 1)")
    g.add_argument("--bead-bh", choices=sorted(BH_CURVES), default="steel-440C",
                   help=f"the {beads}'s saturating B-H curve (%(default)s; used unless {unless})")
    return g


def _add_force_options(p) -> None:
    """The magnet's material, the bead and the gap: shared by ``force`` and ``force-table``."""
    add_magnet_bead_options(p)
    p.add_argument("--gap-um", type=float, default=0.0,
                   help="face-to-bead gap [um] (0 = touching: the limit of small gaps; %(default)s)")


def cmd_force(args) -> dict:
    """Run ``femgran force``; returns the JSON dict (exactly :data:`KEYS`)."""
    for dest in ("diameter_mm", "height_mm", "Br_T", "bead_diameter_mm"):
        require(args, dest, lambda v: math.isfinite(v) and v > 0, "finite and > 0")
    require(args, "recoil_mu", lambda v: math.isfinite(v) and v >= 1, "finite and >= 1")
    require(args, "bead_mu_r", lambda v: math.isfinite(v) and v > 1, "finite and > 1 (a linear magnetic bead)")
    require(args, "gap_um", lambda v: math.isfinite(v) and v >= 0, "finite and >= 0 (0 = touching)")
    r = bead_force(args.diameter_mm * 1e-3, args.height_mm * 1e-3, Br_T=args.Br_T, recoil_mu=args.recoil_mu,
                   bead_diameter=args.bead_diameter_mm * 1e-3, bead_mu_r=args.bead_mu_r, bead_bh=args.bead_bh,
                   gap=args.gap_um * 1e-6, keep_field=args.out is not None)
    result = json_output.force(r)
    if args.out:
        inputs = {k: getattr(args, k) for k in ("diameter_mm", "height_mm", "Br_T", "recoil_mu", "bead_diameter_mm",
                                                "bead_mu_r", "bead_bh", "gap_um")}
        _write_vtu(r.field, args.out / "field.vtu")
        title = (f"D = {args.diameter_mm:g} mm, H = {args.height_mm:g} mm, gap {min(r.gaps_solved_um):g} um\n"
                 f"F = {r.F_N:.3f} N" + (" (at contact, extrapolated)" if r.gap_um == 0 else ""))
        save_figure(_field_figure(r.field, args.diameter_mm * 1e-3, args.height_mm * 1e-3,
                                  args.bead_diameter_mm * 1e-3, min(r.gaps_solved_um) * 1e-6, title),
                    args.out / "field.png")
        write_json(args.out / "provenance.json",
                   provenance("force", inputs, r.timings_s, result=result,
                              gaps_solved_um=list(r.gaps_solved_um), F_at_gaps_N=list(r.F_at_gaps_N)))
    if not args.json:
        where = "at contact (g -> 0)" if r.gap_um == 0 else f"at a gap of {r.gap_um:g} um"
        print(f"F = {r.F_N:.4f} N {where}, estimated error {r.F_error_estimate_rel:.1e} (relative); "
              f"B_z at the face centre {r.B_face_center_T:.4f} T")
        print(f"{r.method}; {r.ndof} unknowns, {r.timings_s['total']:.2f} s")
    return result


def _check_table_options(args) -> None:
    """Every option of ``force-table`` in its unit (a ValueError naming it), before any work."""
    if args.out is None:
        raise ValueError("femgran force-table needs --out DIR")
    require(args, "workers", lambda v: v >= 1, ">= 1")
    for dest in ("diameters_mm", "heights_mm"):
        bad = [v for v in getattr(args, dest) if not (math.isfinite(v) and v > 0)]
        if bad:
            raise ValueError(f"{option(dest)} values must be finite and > 0, got {bad[0]:g}")
    for dest in ("Br_T", "bead_diameter_mm", "level"):
        require(args, dest, lambda v: math.isfinite(v) and v > 0, "finite and > 0")
    require(args, "level", lambda v: v >= FORCE_LEVEL_MIN,
            f">= {FORCE_LEVEL_MIN:g} (a million times the elements of level 1)")
    require(args, "level", lambda v: v <= FORCE_LEVEL_MAX,
            f"<= {FORCE_LEVEL_MAX:g} (coarser meshes leave the gap unresolved: 1 % error at 8, 5 % at 16)")
    require(args, "Br_T", lambda v: v <= 10, "<= 10 (a remanence) [T]")
    require(args, "recoil_mu", lambda v: math.isfinite(v) and v >= 1, "finite and >= 1")
    require(args, "bead_mu_r", lambda v: math.isfinite(v) and v > 1, "finite and > 1 (a linear magnetic bead)")
    require(args, "gap_um", lambda v: math.isfinite(v) and v >= 0, "finite and >= 0 (0 = touching)")
    lo, hi = RATIO_RANGE
    d, g = args.bead_diameter_mm, args.gap_um * 1e-3  # [mm]
    for D in args.diameters_mm:
        if not lo <= d / D <= hi:
            raise ValueError(f"--bead-diameter-mm {d:g} with --diameters-mm {D:g}: bead / magnet diameter = "
                             f"{d / D:.3g} is outside [{lo:g}, {hi:g}] (what the force model's meshes are graded for)")
        for H in args.heights_mm:
            if not lo <= H / D <= hi:
                raise ValueError(f"--heights-mm {H:g} with --diameters-mm {D:g}: height / diameter = {H / D:.3g} "
                                 f"is outside [{lo:g}, {hi:g}] (what the force model's meshes are graded for)")
            L = max(D / 2, H, d / 2)
            if g > 0 and not GAP_RANGE_REL[0] * L <= g <= GAP_RANGE_REL[1] * L:
                raise ValueError(f"--gap-um {args.gap_um:g} with --diameters-mm {D:g} --heights-mm {H:g} is outside "
                                 f"[{GAP_RANGE_REL[0] * L * 1e3:.3g}, {GAP_RANGE_REL[1] * L * 1e3:.3g}] um "
                                 f"({GAP_RANGE_REL[0]:g} to {GAP_RANGE_REL[1]:g} times the largest body size; "
                                 "0 = touching)")


def _table_kwargs(args) -> dict:
    return dict(Br_T=args.Br_T, recoil_mu=args.recoil_mu, bead_diameter=args.bead_diameter_mm * 1e-3,
                bead_mu_r=args.bead_mu_r, bead_bh=args.bead_bh, gap=args.gap_um * 1e-6, level=args.level)


def cmd_force_table(args) -> dict:
    """Run ``femgran force-table``; writes force_table.csv, its .json sidecar and provenance.json into ``--out``."""
    _check_table_options(args)
    D, H = [v * 1e-3 for v in args.diameters_mm], [v * 1e-3 for v in args.heights_mm]
    kw = _table_kwargs(args)
    check_table_inputs(D, H, **kw)  # the library's own checks (the same force_table makes), still before any work
    cache = ResultCache(enabled=not args.no_cache)
    n = entries_to_compute(D, H, cache=cache, **kw)
    if n:
        procs = min(args.workers or os.cpu_count() or 1, n)
        seconds, nbytes = entry_cost(args.level, kw["gap"])
        size_guard(args, f"computing {n} force entr{'y' if n == 1 else 'ies'} at --level {args.level:g}",
                   nbytes=procs * nbytes, seconds=math.ceil(n / procs) * seconds)
    t = time.perf_counter()
    tab = force_table(D, H, **kw, workers=args.workers, cache=cache, progress=not args.json)
    wall = time.perf_counter() - t
    rows = [(float(args.diameters_mm[i]), float(args.heights_mm[j]), float(tab.F_N[i, j]),
             float(tab.F_error_estimate_rel[i, j]), float(tab.B_face_center_T[i, j]))
            for i in range(len(D)) for j in range(len(H))]
    write_csv(args.out / "force_table.csv", FORCE_TABLE_COLUMNS, rows)
    inputs = {k: getattr(args, k) for k in ("diameters_mm", "heights_mm", "Br_T", "recoil_mu", "bead_diameter_mm",
                                            "bead_mu_r", "bead_bh", "gap_um", "level", "no_cache")}
    if args.bead_mu_r is not None:
        inputs["bead_bh"] = None  # not used: the bead is linear
    side = provenance("force-table", inputs, {"total": wall}, columns=FORCE_TABLE_COLUMNS, units=FORCE_TABLE_UNITS,
                      method=tab.method, cached=tab.n_cached,
                      per_geometry=[{"D_mm": r[0], "H_mm": r[1], "ndof": int(tab.ndof[i, j])}
                                    for (i, j), r in zip(np.ndindex(*tab.shape), rows)])
    write_json(args.out / "force_table.json", side)  # the table's sidecar ...
    write_json(args.out / "provenance.json", side)  # ... and the provenance every --out folder has
    result = json_output.force_table(len(rows), wall, "force_table.csv", tab.n_cached)
    if not args.json:
        print(f"{len(rows)} forces ({tab.n_cached} from the cache) in {wall:.1f} s: force_table.csv + .json")
        for r, e in zip(rows, tab.F_error_estimate_rel.ravel()):
            print(f"  D = {r[0]:g} mm, H = {r[1]:g} mm: F = {r[2]:.4f} N (est. error {e:.1e}), "
                  f"B_face {r[4]:.4f} T")
    return result


def _write_vtu(field, path: Path) -> Path:
    """The field on the (r, z) mesh as VTU (points (r, z, 0)), written atomically."""
    import meshio

    x = np.column_stack([field.points_m, np.zeros(len(field.points_m))])
    B = np.column_stack([field.B_T, np.zeros(len(field.B_T))])
    Bc = np.column_stack([field.B_cells_T, np.zeros(len(field.B_cells_T))])
    mesh = meshio.Mesh(x, [("triangle", field.triangles)],
                       point_data={"B_T": B, "B_magnitude_T": np.linalg.norm(B, axis=1), "psi_Wb": field.psi_Wb},
                       cell_data={"B_centroid_T": [Bc], "B_centroid_magnitude_T": [np.linalg.norm(Bc, axis=1)]})
    return atomic_write_mesh(path, mesh)


def _field_figure(field, D: float, H: float, d: float, gap: float, title: str):
    """|B| (colour) and field lines (contours of r A_φ) about magnet and bead, mirrored to r < 0."""
    from matplotlib.figure import Figure  # no pyplot: no global state, no GUI backend
    from matplotlib.patches import Circle, Rectangle
    from matplotlib.tri import Triangulation

    x, tri = field.points_m * 1e3, field.triangles
    b = np.linalg.norm(field.B_cells_T, axis=1)
    fig = Figure(figsize=(5.5, 7), layout="constrained")
    ax = fig.add_subplot()
    for sgn in (1, -1):
        T = Triangulation(sgn * x[:, 0], x[:, 1], tri)
        pc = ax.tripcolor(T, facecolors=b, cmap="viridis", vmin=0, vmax=float(np.percentile(b, 99.5)))
        ax.tricontour(T, field.psi_Wb, levels=np.linspace(0, field.psi_Wb.max(), 24)[1:], colors="w",
                      linewidths=0.5)
    ax.add_patch(Rectangle((-D / 2 * 1e3, 0), D * 1e3, H * 1e3, fill=False, ec="r", lw=1))
    ax.add_patch(Circle((0, (H + gap + d / 2) * 1e3), d / 2 * 1e3, fill=False, ec="r", lw=1))
    half = 1.5 * max(D, d) * 1e3
    ax.set(xlim=(-half, half), ylim=(-0.15 * H * 1e3, (H + gap + 1.3 * d) * 1e3), aspect="equal",
           xlabel="r [mm]", ylabel="z [mm]", title=title)
    fig.colorbar(pc, ax=ax, label="|B| [T]", shrink=0.6)
    return fig
