"""``femgran array-force-table``: F and F0 over magnet diameters x heights for both polarities (cached)."""

from __future__ import annotations

import math
import os
import time

from .. import paper
from .._cache import ResultCache
from .._io import provenance, write_csv, write_json
from ..limits import FORCE_LEVEL_MAX, FORCE_LEVEL_MIN
from . import json_output
from ._options import add_common, require, size_guard
from .array_force import add_array_material_options, array_material_from_args, parse_beads

__all__ = ["register", "cmd_array_force_table", "ARRAY_TABLE_COLUMNS"]

ARRAY_TABLE_COLUMNS = ["polarity", "D_mm", "H_mm", "F_N", "F_error_estimate_rel", "F0_N", "F0_error_estimate_rel"]
ARRAY_TABLE_UNITS = {"D_mm": "mm", "H_mm": "mm", "F_N": "N", "F0_N": "N (> 0: the beads attract)",
                     "F_error_estimate_rel": "1", "F0_error_estimate_rel": "1"}


def register(sub) -> None:
    """Add ``array-force-table`` to the ``femgran`` subparsers."""
    what = "F and F0 of a bead chain on a magnet array over diameters x heights, both polarities (needs --out DIR)"
    p = sub.add_parser("array-force-table", help=what,
                       description=what + ": the table, the figure of the F = 10 N and F0 = 4 N contours and "
                                          "provenance go there.")
    p.add_argument("--diameters-mm", type=float, nargs="+", required=True,
                   help="magnet diameters [mm] (each below the bead pitch)")
    p.add_argument("--heights-mm", type=float, nargs="+", required=True, help="magnet heights [mm]")
    p.add_argument("--polarities", nargs="+", choices=("alternating", "equal"), default=["alternating", "equal"],
                   help="neighbouring magnets antiparallel and/or parallel (%(default)s)")
    p.add_argument("--beads", default="5", help="N beads on N magnets, or 'periodic' (default: %(default)s)")
    add_array_material_options(p)
    p.add_argument("--level", type=float, default=1.0, help="mesh-size factor (%(default)s)")
    p.add_argument("--F-target-N", type=float, default=paper.F_N,
                   help="the measured bead-magnet force drawn on the figure [N] (%(default)s)")
    p.add_argument("--F0-target-N", type=float, default=paper.F0_N,
                   help="the measured bead-bead force drawn on the figure [N] (%(default)s)")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: CPU count)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="compute on the Dask distributed cluster at ADDRESS (tcp://host:8786) instead of local "
                        "processes (default: local)")
    p.add_argument("--scheduler-timeout-s", type=float, default=10.0,
                   help="how long to wait for the scheduler [s] (%(default)s)")
    p.add_argument("--no-cache", action="store_true", help="compute every entry (neither read nor store the cache)")
    add_common(p)
    p.set_defaults(func=cmd_array_force_table)


def cmd_array_force_table(args) -> dict:
    """Run ``femgran array-force-table``: array_force_table.csv, .json sidecar, array_forces.png, provenance.json."""
    from ..fem.magnetostatics.array_table import array_entries_to_compute, array_entry_cost, array_force_table

    if args.out is None:
        raise ValueError("femgran array-force-table needs --out DIR")
    beads = parse_beads(args.beads)
    bead = array_material_from_args(args)
    for dest in ("level", "F_target_N", "F0_target_N"):
        require(args, dest, lambda v: math.isfinite(v) and v > 0, "finite and > 0")
    require(args, "level", lambda v: FORCE_LEVEL_MIN <= v <= FORCE_LEVEL_MAX,
            f"in [{FORCE_LEVEL_MIN:g}, {FORCE_LEVEL_MAX:g}] (the mesh-size factor)")
    require(args, "workers", lambda v: v >= 1, ">= 1")
    require(args, "scheduler_timeout_s", lambda v: math.isfinite(v) and v > 0, "finite and > 0")
    for dest in ("diameters_mm", "heights_mm"):
        bad = [v for v in getattr(args, dest) if not (math.isfinite(v) and v > 0)]
        if bad:
            raise ValueError(f"--{dest.replace('_', '-')} values must be finite and > 0, got {bad[0]:g}")
    D, H = [v * 1e-3 for v in args.diameters_mm], [v * 1e-3 for v in args.heights_mm]
    kw = dict(polarities=tuple(dict.fromkeys(args.polarities)), beads=beads, Br_T=args.Br_T,
              recoil_mu=args.recoil_mu, bead_diameter=args.bead_diameter_mm * 1e-3, gap=args.gap_um * 1e-6,
              level=args.level, **bead)
    cache = ResultCache(enabled=not args.no_cache)
    n = array_entries_to_compute(D, H, cache=cache, **kw)
    if n and args.scheduler is None:  # a cluster brings its own time
        procs = min(args.workers or os.cpu_count() or 1, n)
        size_guard(args, f"computing {n} array-force entries at --level {args.level:g}",
                   seconds=math.ceil(n / procs) * array_entry_cost(beads, args.level))
    t = time.perf_counter()
    tab = array_force_table(D, H, **kw, workers=args.workers, cache=cache, progress=not args.json,
                            scheduler=args.scheduler, scheduler_timeout_s=args.scheduler_timeout_s)
    wall = time.perf_counter() - t
    rows = [(pol, float(tab.D_m[i]) * 1e3, float(tab.H_m[j]) * 1e3, float(tab.F_N[p, i, j]),
             float(tab.F_error_estimate_rel[p, i, j]), float(tab.F0_N[p, i, j]),
             float(tab.F0_error_estimate_rel[p, i, j]))
            for p, pol in enumerate(tab.polarities) for i in range(tab.D_m.size) for j in range(tab.H_m.size)]
    write_csv(args.out / "array_force_table.csv", ARRAY_TABLE_COLUMNS, rows)
    contours = {pol: {"F": tab.contour("F_N", args.F_target_N, pol), "F0": tab.contour("F0_N", args.F0_target_N, pol)}
                for pol in tab.polarities}
    inputs = {k: getattr(args, k) for k in ("diameters_mm", "heights_mm", "polarities", "beads", "Br_T",
                                            "recoil_mu", "bead_diameter_mm", "bead_mu_r", "bead_bh", "bead_Js_T",
                                            "bead_mu_i", "gap_um", "level", "F_target_N", "F0_target_N", "no_cache")}
    side = provenance("array-force-table", inputs, {"total": wall}, columns=ARRAY_TABLE_COLUMNS,
                      units=ARRAY_TABLE_UNITS, cached=tab.n_cached,
                      contours_mm={pol: {k: [list(x) for x in v] for k, v in c.items()} for pol, c in contours.items()})
    write_json(args.out / "array_force_table.json", side)
    from ..report.plots import array_force_figure, save_figure

    save_figure(array_force_figure(tab, F_N=args.F_target_N, F0_N=args.F0_target_N), args.out / "array_forces.png")
    write_json(args.out / "provenance.json", side)
    result = json_output.array_force_table(len(rows), wall, "array_force_table.csv", "array_forces.png",
                                           tab.n_cached, contours)
    if not args.json:
        print(f"{len(rows)} entries ({tab.n_cached} from the cache) in {wall:.1f} s: array_force_table.csv, "
              "array_forces.png")
        for r in rows:
            f0 = "n/a" if math.isnan(r[5]) else f"{r[5]:+.3f} N"
            print(f"  {r[0]:<11} D = {r[1]:g} mm, H = {r[2]:g} mm: F = {r[3]:.3f} N, F0 = {f0}")
    return result
