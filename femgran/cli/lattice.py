"""``femgran stiffness``, ``dispersion``, ``fit-shear``: the chain on rigid magnets."""

from __future__ import annotations

import time
from pathlib import Path

from .. import paper
from .._io import provenance, write_csv, write_json
from ..report import DISPERSION_COLUMNS, dispersion_rows, stiffness_rows
from ..report.plots import dispersion_figure, save_figure
from . import json_output
from ._options import add_chain_options, add_common, chain_inputs, option, planes_of, setup_from_args, size_guard

__all__ = ["register"]


def register(sub) -> None:
    """Add this group's commands to the ``femgran`` subparsers."""
    p = sub.add_parser("stiffness", help="Hertz-Mindlin contact stiffnesses and the dimensionless etas")
    add_chain_options(p)
    add_common(p)
    p.set_defaults(func=cmd_stiffness)

    p = sub.add_parser("dispersion", help="rigid-substrate dispersion: bands, gaps, ZGV points")
    add_chain_options(p)
    p.add_argument("--plane", choices=("sagittal", "horizontal", "both"), default="both",
                   help="sagittal (u_x, u_y, phi_z), horizontal (u_z, phi_x, phi_y) or both planes (%(default)s)")
    p.add_argument("--nk", type=int, default=201, help="k-points over [0, pi/a] (%(default)s)")
    add_common(p)
    p.set_defaults(func=cmd_dispersion)

    p = sub.add_parser("fit-shear", help="the substrate shear stiffness giving a measured lower gap edge")
    add_chain_options(p)
    p.add_argument("--gap-edge-Hz", type=float, default=paper.MEASURED_GAP_EDGE_HZ,
                   help="measured upper edge of the gap starting at 0 Hz [Hz] (%(default)s)")
    add_common(p)
    p.set_defaults(func=cmd_fit_shear)


def cmd_stiffness(args) -> dict:
    setup = setup_from_args(args)
    result = json_output.stiffness(setup)
    if args.out:
        write_csv(args.out / "stiffness.csv", ["quantity", "value", "unit"], stiffness_rows(setup))
        write_json(args.out / "provenance.json", provenance("stiffness", chain_inputs(args), result=result))
    if not args.json:
        print("\n".join([f"{'quantity':>8}  value"] + [f"{k:>8}  {v:.4g}" for k, v in result.items()]))
    return result


def _write_dispersion(out: Path, disp, planes, title, inputs, timings) -> None:
    write_csv(out / "dispersion.csv", DISPERSION_COLUMNS, dispersion_rows(disp, planes))
    t = time.perf_counter()
    save_figure(dispersion_figure(disp, planes, title), out / "dispersion.png")
    timings["plot"] = time.perf_counter() - t
    write_json(out / "provenance.json", provenance("dispersion", inputs, timings))


def cmd_dispersion(args) -> dict:
    if args.nk < 3:
        raise ValueError(f"--nk must be >= 3, got {args.nk}")
    setup = setup_from_args(args)
    planes = planes_of(args)
    # Bands keeps eigenvectors and polarisations: ~ 3 x nk x 6 x 6 complex numbers
    size_guard(args, f"--nk {args.nk}", nbytes=3 * args.nk * 36 * 16.0)
    t = time.perf_counter()
    from ..lattice import analyse_dispersion, bead_chain_cell  # SciPy's optimisers: not for stiffness

    disp = analyse_dispersion(bead_chain_cell(setup), nk=args.nk, planes=planes)
    timings = {"solve": time.perf_counter() - t}
    result = json_output.dispersion(disp, setup, planes)
    if args.out:
        title = f"rigid substrate, K̃_S = {setup.Kt_S:.3g} N/m (η2 = {setup.eta2:.3g})"
        _write_dispersion(args.out, disp, planes, title, dict(chain_inputs(args), plane=args.plane, nk=args.nk),
                          timings)
    if not args.json:
        print(f"f0 = {setup.f0_Hz:.1f} Hz, eta2 = {setup.eta2:.4g} (Kt_S = {setup.Kt_S:.4g} N/m)")
        for p in planes:
            gaps = ", ".join(f"[{lo:.0f}, {hi:.0f}]" for lo, hi in disp.gaps[p]) or "none"
            print(f"{p}: gaps (Hz) {gaps}")
            for z in disp.zgv[p]:
                print(f"  ZGV band {z.band}: k = {z.k_pi_over_a:.4f} pi/a, f = {z.f_Hz:.1f} Hz")
        if args.out:
            print("wrote dispersion.csv, dispersion.png and provenance.json")
    return result


def cmd_fit_shear(args) -> dict:
    for dest in ("Kt_S_N_per_m", "eta2"):
        if getattr(args, dest) is not None:
            raise ValueError(f"fit-shear fits the substrate shear stiffness: {option(dest)} is not an input here")
    setup = setup_from_args(args)
    from ..lattice import fit_substrate_shear, lower_gap_edge_Hz

    kts = fit_substrate_shear(args.gap_edge_Hz, setup)
    fitted = setup.with_substrate(Kt_S=kts)
    result = json_output.fit_shear(kts, fitted, lower_gap_edge_Hz(fitted))
    if args.out:
        write_json(args.out / "fit_shear.json", result)
        write_json(args.out / "provenance.json",
                   provenance("fit-shear", dict(chain_inputs(args), gap_edge_Hz=args.gap_edge_Hz), result=result))
    if not args.json:
        print(f"Kt_S = {kts:.4g} N/m (eta2 = {fitted.eta2:.4g}) gives a lower sagittal gap edge of "
              f"{result['gap_edge_Hz']:.2f} Hz (target {args.gap_edge_Hz:g} Hz)")
    return result
