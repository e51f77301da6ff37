"""``femgran force``: the static pull of an axially magnetised cylinder on the bead on its axis (DESIGN §10)."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from .. import paper
from .._io import provenance, write_json
from ..fem.magnetostatics import BH_CURVES, BR_T, RECOIL_MU, bead_force
from ..report.plots import save_figure
from ._options import add_common, require

__all__ = ["register", "cmd_force", "KEYS"]

#: The JSON keys of ``femgran force --json`` (a contract: DESIGN §9).
KEYS = ("F_N", "F_error_estimate_rel", "gap_um", "B_face_center_T", "method", "ndof", "timings_s")


def register(sub) -> None:
    """Add ``force`` to the ``femgran`` subparsers."""
    p = sub.add_parser("force", help="static pull of a magnet on the bead on its axis (axisymmetric magnetostatic FEM)")
    p.add_argument("--diameter-mm", type=float, required=True, help="magnet diameter [mm]")
    p.add_argument("--height-mm", type=float, required=True, help="magnet height [mm]")
    p.add_argument("--Br-T", type=float, default=BR_T, help="remanence [T] (%(default)s)")
    p.add_argument("--recoil-mu", type=float, default=RECOIL_MU, help="recoil relative permeability (%(default)s)")
    p.add_argument("--bead-diameter-mm", type=float, default=paper.BEAD_DIAMETER_M * 1e3,
                   help="bead diameter [mm] (%(default)s)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--bead-mu-r", type=float, default=None, help="a linear bead of this relative permeability (> 1)")
    g.add_argument("--bead-bh", choices=sorted(BH_CURVES), default="steel-440C",
                   help="the bead's saturating B-H curve (%(default)s; used unless --bead-mu-r)")
    p.add_argument("--gap-um", type=float, default=0.0,
                   help="face-to-bead gap [um] (0 = touching: the limit of small gaps; %(default)s)")
    add_common(p)
    p.set_defaults(func=cmd_force)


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
    result = {k: getattr(r, k) for k in KEYS}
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


def _write_vtu(field, path: Path) -> Path:
    """The field on the (r, z) mesh as VTU (points (r, z, 0)), written atomically."""
    import meshio

    x = np.column_stack([field.points_m, np.zeros(len(field.points_m))])
    B = np.column_stack([field.B_T, np.zeros(len(field.B_T))])
    Bc = np.column_stack([field.B_cells_T, np.zeros(len(field.B_cells_T))])
    mesh = meshio.Mesh(x, [("triangle", field.triangles)],
                       point_data={"B_T": B, "B_magnitude_T": np.linalg.norm(B, axis=1), "psi_Wb": field.psi_Wb},
                       cell_data={"B_centroid_T": [Bc], "B_centroid_magnitude_T": [np.linalg.norm(Bc, axis=1)]})
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.vtu")
    try:
        mesh.write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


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
