"""``femgran array-force``: F (bead onto magnet) and F0 (bead on bead) of a bead chain on a magnet array."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .._io import atomic_write_mesh
from ..fem.magnetostatics import FrohlichCurve
from . import json_output
from ._options import add_common, require, size_guard
from .force import add_magnet_bead_options

__all__ = ["register", "cmd_array_force", "KEYS", "parse_beads", "add_array_material_options",
           "array_material_from_args"]

#: The JSON keys of ``femgran array-force --json`` (a contract: DESIGN §9, issue 20; defined in :mod:`.json_output`).
KEYS = json_output.keys("array-force")


def parse_beads(text: str):
    """--beads: an integer 1..41 or ``"periodic"`` (a ValueError naming the option otherwise)."""
    if text == "periodic":
        return text
    try:
        n = int(text)
    except ValueError:
        raise ValueError(f"--beads must be an integer >= 1 or 'periodic', got {text!r}") from None
    if n < 1:
        raise ValueError(f"--beads must be an integer >= 1 or 'periodic', got {n}")
    if n > 41:
        raise ValueError(f"--beads must be <= 41 (the mesh grows with N; use 'periodic'), got {n}")
    return n


def add_array_material_options(p) -> None:
    """The magnets' material, the beads and the gap: shared by ``array-force`` and ``array-force-table``."""
    g = add_magnet_bead_options(p, "bead", "--bead-mu-r or --bead-Js-T")
    g.add_argument("--bead-Js-T", type=float, default=None,
                   help="a Frohlich-Kennelly bead curve of this saturation polarisation [T] (with --bead-mu-i)")
    p.add_argument("--bead-mu-i", type=float, default=None, help="its initial relative permeability (> 1)")
    p.add_argument("--gap-um", type=float, default=0.0,
                   help="bead-magnet and bead-bead gap [um] (0 = touching, on Hertz flats; %(default)s)")


def array_material_from_args(args) -> dict:
    """The bead keyword of :func:`array_force` (``bead_mu_r`` or ``bead_bh``), every shared option checked."""
    for dest in ("Br_T", "bead_diameter_mm"):
        require(args, dest, lambda v: math.isfinite(v) and v > 0, "finite and > 0")
    require(args, "Br_T", lambda v: v <= 10, "<= 10 (a remanence) [T]")
    require(args, "recoil_mu", lambda v: math.isfinite(v) and v >= 1, "finite and >= 1")
    require(args, "bead_mu_r", lambda v: math.isfinite(v) and v > 1, "finite and > 1 (a linear magnetic bead)")
    require(args, "gap_um", lambda v: math.isfinite(v) and v >= 0, "finite and >= 0 (0 = touching)")
    if args.bead_Js_T is not None or args.bead_mu_i is not None:
        if args.bead_Js_T is None or args.bead_mu_i is None:
            raise ValueError("--bead-Js-T and --bead-mu-i go together (a custom Frohlich-Kennelly curve)")
        require(args, "bead_Js_T", lambda v: math.isfinite(v) and v > 0, "finite and > 0 (a monotone B-H curve)")
        require(args, "bead_mu_i", lambda v: math.isfinite(v) and v > 1, "finite and > 1 (a monotone B-H curve)")
        return dict(bead_bh=FrohlichCurve(Js_T=args.bead_Js_T, mu_i=args.bead_mu_i))
    if args.bead_mu_r is not None:
        return dict(bead_mu_r=args.bead_mu_r)
    return dict(bead_bh=args.bead_bh)


def register(sub) -> None:
    """Add ``array-force`` to the ``femgran`` subparsers."""
    p = sub.add_parser("array-force", help="F and F0 of a bead chain on a magnet array (3D nonlinear magnetostatic FEM)")
    p.add_argument("--diameter-mm", type=float, required=True, help="magnet diameter [mm] (< the bead pitch)")
    p.add_argument("--height-mm", type=float, required=True, help="magnet height [mm]")
    p.add_argument("--beads", type=str, default="5", help="N beads on N magnets, or 'periodic' (N -> inf; F only) (%(default)s)")
    p.add_argument("--polarity", choices=("alternating", "equal"), default="alternating",
                   help="neighbouring magnets antiparallel or parallel (%(default)s)")
    add_array_material_options(p)
    p.add_argument("--level", type=float, default=1.0,
                   help="mesh-size factor (%(default)s; the error estimate adds a solve at 1.5x it; "
                        "0.7 for F0 to ~1e-3, at 3-4x the time)")
    add_common(p)
    p.set_defaults(func=cmd_array_force)


def _check(args):
    """Every option in its unit (a ValueError naming it), before any work; returns (beads, bead model)."""
    beads = parse_beads(args.beads)
    for dest in ("diameter_mm", "height_mm", "level"):
        require(args, dest, lambda v: math.isfinite(v) and v > 0, "finite and > 0")
    require(args, "level", lambda v: v <= 8, "<= 8")
    bead = array_material_from_args(args)
    pitch = args.bead_diameter_mm + args.gap_um * 1e-3
    if args.diameter_mm >= pitch:
        raise ValueError(f"--diameter-mm {args.diameter_mm:g} must be < the bead pitch {pitch:g} mm "
                         "(neighbouring magnets would overlap)")
    return beads, bead


def cmd_array_force(args) -> dict:
    """Run ``femgran array-force``; returns the JSON dict (exactly :data:`KEYS`)."""
    from ..fem.magnetostatics.array import array_force

    beads, bead = _check(args)
    n_model = 1 if beads == "periodic" else (beads + 1) // 2  # beads in the meshed half
    size_guard(args, f"array-force with {args.beads} beads at --level {args.level:g}",
               nbytes=4e8 * n_model / args.level**3, seconds=40.0 * n_model / args.level**3)
    r = array_force(args.diameter_mm * 1e-3, args.height_mm * 1e-3, beads=beads, polarity=args.polarity,
                    Br_T=args.Br_T, recoil_mu=args.recoil_mu, bead_diameter=args.bead_diameter_mm * 1e-3,
                    gap=args.gap_um * 1e-6, level=args.level, keep_field=args.out is not None, **bead)
    result = json_output.array_force(r)
    if args.out:
        from .._io import provenance, write_json
        from ..report.plots import save_figure

        _write_vtu(r.field, args.out / "field.vtu")
        title = (f"{args.beads} beads, {args.polarity}, D = {args.diameter_mm:g} mm, H = {args.height_mm:g} mm\n"
                 f"F = {r.F_N:.3f} N" + ("" if r.F0_N is None else f", F0 = {r.F0_N:.3f} N"))
        save_figure(_plane_figure(r.field, title), args.out / "field.png")
        inputs = {k: getattr(args, k) for k in ("diameter_mm", "height_mm", "beads", "polarity", "Br_T", "recoil_mu",
                                                "bead_diameter_mm", "bead_mu_r", "bead_bh", "bead_Js_T", "bead_mu_i",
                                                "gap_um", "level")}
        write_json(args.out / "provenance.json",
                   provenance("array-force", inputs, r.timings_s, result=result, method=r.method,
                              flat_radius_um=list(r.flat_radius_um), F_fine_N=r.F_fine_N, F_coarse_N=r.F_coarse_N,
                              F0_fine_N=r.F0_fine_N, F0_coarse_N=r.F0_coarse_N))
    if not args.json:
        print(f"F = {r.F_N:.3f} N (middle bead, est. error {r.F_error_estimate_rel:.1e})"
              + ("" if r.F0_N is None else f", F0 = {r.F0_N:.3f} N (middle contact, "
                 f"est. error {r.F0_error_estimate_rel:.1e}; > 0 attracts)"))
        print("F per bead [N]: " + ", ".join(f"{v:.3f}" for v in r.F_N_per_bead))
        if r.F0_N_per_contact:
            print("F0 per contact [N]: " + ", ".join(f"{v:.3f}" for v in r.F0_N_per_contact))
        print(f"{r.method}; {r.ndof} unknowns, {r.timings_s['total']:.1f} s")
    return result


def _write_vtu(field, path: Path) -> Path:
    """The meshed part's tetrahedra with B per cell (and |B|, the region number), written atomically."""
    import meshio

    B = field.B_T
    mesh = meshio.Mesh(field.points_m, [("tetra", field.tets)],
                       cell_data={"B_T": [B], "B_magnitude_T": [np.linalg.norm(B, axis=1)],
                                  "region": [field.region.astype(np.int32)]})
    return atomic_write_mesh(path, mesh)


def _plane_figure(field, title: str):
    """|B| on the symmetry plane z = 0 (the faces of the tetrahedra lying in it), mirrored to x < 0."""
    from matplotlib.figure import Figure
    from matplotlib.tri import Triangulation

    p, t = field.points_m, field.tets
    on = np.abs(p[:, 2]) < 1e-9 * np.abs(p).max()
    faces, cells = [], []
    for drop in range(4):  # each tetrahedron's face without vertex `drop`
        f = np.delete(t, drop, axis=1)
        keep = on[f].all(axis=1)
        faces.append(f[keep])
        cells.append(np.flatnonzero(keep))
    faces, cells = np.concatenate(faces), np.concatenate(cells)
    b = np.linalg.norm(field.B_T[cells], axis=1)
    x, y = p[:, 0] * 1e3, p[:, 1] * 1e3
    fig = Figure(figsize=(9, 4.5), layout="constrained")
    ax = fig.add_subplot()
    vmax = float(np.percentile(b, 99.5))
    for sgn in (1, -1):
        pc = ax.tripcolor(Triangulation(sgn * x, y, faces), facecolors=b, cmap="viridis", vmin=0, vmax=vmax)
    beads = np.unique(field.region[cells])
    top = max(float(y[field.tets[field.region == i]].max()) for i in beads if field.regions[i].startswith("bead")) \
        if any(field.regions[i].startswith("bead") for i in beads) else float(y.max())
    ax.set(xlim=(-1.1 * top, 1.1 * top), ylim=(-0.1 * top, 1.15 * top), aspect="equal", xlabel="x [mm]",
           ylabel="y [mm]", title=title)
    fig.colorbar(pc, ax=ax, label="|B| [T] on the plane z = 0", shrink=0.8)
    return fig
