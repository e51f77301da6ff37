"""``femgran substrate``, ``table``, ``coupled``, ``complex-bands``, ``chain``: the chain on FEM magnets."""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace

import numpy as np

from .. import paper
from .._io import provenance, write_csv, write_json
from ..coupling import chain_on_magnet, coupled_cell, dynamic_substrate, magnet_participation
from ..coupling.tables import TABLE_COLUMNS, TABLE_UNITS, SweepSpec, substrate_table
from ..fem.solution import solve_magnet
from ..report import COUPLED_COLUMNS, coupled_rows
from ..report.figures import coupled_figure
from ..report.plots import chain_spectrum_figure, paper_layout_figure, plot_complex_bands, save_figure
from ..limits import LOSS_FACTOR_MAX, LOSS_FACTOR_REASON, MAX_FREQUENCIES, SECONDS_PER_FEM_SOLVE
from ..lattice import (
    SHEAR_MODELS,
    analyse_dispersion,
    bead_chain_cell,
    complex_bands,
    finite_chain_spectrum,
    lower_gap_edge_Hz,
    solve_frequencies,
)
from ._options import (
    check_geometry,
    dof_guard,
    modal_guard,
    materials_from_args,
    one_magnet,
    option,
    positive,
    require,
    size_guard,
    add_chain_options,
    add_common,
    add_magnet_options,
    assumption_note,
    chain_inputs,
    contact_from_args,
    frequencies,
    magnet_from_args,
    magnet_inputs,
    planes_of,
    setup_from_args,
)
from . import json_output
from .magnet import check_cutoff, compliance_of

__all__ = ["register"]


def register(sub) -> None:
    """Add this group's commands to the ``femgran`` subparsers."""
    p = sub.add_parser("coupled", help="dispersion of the chain on FEM magnets (bead + reduced magnet cell)")
    add_chain_options(p)
    add_magnet_options(p)
    p.add_argument("--plane", choices=("sagittal", "horizontal", "both"), default="both",
                   help="sagittal (u_x, u_y, phi_z), horizontal (u_z, phi_x, phi_y) or both planes (%(default)s)")
    p.add_argument("--nk", type=int, default=201, help="k-points over [0, pi/a] (%(default)s)")
    p.add_argument("--n-modes", type=int, default=None, help="retained magnet modes (default: by cut-off)")
    p.add_argument("--cutoff-factor", type=float, default=2.5,
                   help="retain magnet modes up to this multiple of the top band frequency (%(default)s)")
    add_common(p)
    p.set_defaults(func=cmd_coupled)

    for name, helptext, func in (
        ("complex-bands", "complex wavenumbers k(f) of the chain: propagating and evanescent waves",
         cmd_complex_bands),
        ("chain", "finite-chain spectrum: velocity of the last bead, driven at the first", cmd_chain),
    ):
        p = sub.add_parser(name, help=helptext)
        add_chain_options(p)
        add_magnet_options(p)
        p.add_argument("--substrate", choices=("rigid", "fem"), default="rigid",
                       help="rigid magnet (contact springs only) or the FEM magnet's dynamic compliance (%(default)s)")
        p.add_argument("--f-Hz", type=float, nargs="+", default=None,
                       help="frequencies [Hz] (default: --f-range-Hz's, else 100 Hz to 15 kHz)")
        p.add_argument("--f-range-Hz", type=float, nargs=3, metavar=("LO", "HI", "N"), default=None,
                       help="N frequencies from LO to HI [Hz] (default: 100 Hz to 15 kHz)")
        if name == "chain":
            p.add_argument("--beads", type=int, default=15, help="number of beads (%(default)s)")
            p.add_argument("--drive", choices=("x", "y", "z"), default="x", help="drive direction at bead 1 (%(default)s)")
            p.add_argument("--drive-kind", choices=("force", "displacement"), default="force",
                           help="a unit force on bead 1, or its prescribed unit displacement (a transducer) (%(default)s)")
            p.add_argument("--loss-factor", type=float, default=0.01, help="hysteretic loss factor (%(default)s)")
        add_common(p)
        p.set_defaults(func=func)

    p = sub.add_parser("substrate", help="effective substrate stiffness of a bead on an FEM magnet, and the gap edge")
    add_magnet_options(p)
    add_chain_options(p, value_model=True)
    add_common(p)
    p.set_defaults(func=cmd_substrate)

    what = "substrate-stiffness tables over geometry, force, shear model and frequency (needs --out DIR)"
    p = sub.add_parser("table", help=what, description=what + ": it writes substrate_table.csv there.")
    add_magnet_options(p, geometry=False)
    add_chain_options(p, value_model=True)
    p.add_argument("--diameters-mm", type=float, nargs="+", default=[10.0], help="magnet diameters [mm] (%(default)s)")
    p.add_argument("--heights-mm", type=float, nargs="+", default=[4.0, 42.94], help="magnet heights [mm] (%(default)s)")
    p.add_argument("--forces-N", type=float, nargs="+", default=[paper.F_N],
                   help="bead-magnet static forces F [N] (%(default)s)")
    p.add_argument("--shear-models", nargs="+", choices=SHEAR_MODELS, default=["hertz", "rough"],
                   help="contact shear models: Mindlin, rough F/lambda, a given value (%(default)s)")
    p.add_argument("--f-Hz", type=float, nargs="+", default=[0.0], help="frequencies [Hz] (%(default)s: static)")
    p.add_argument("--f-range-Hz", type=float, nargs=3, metavar=("LO", "HI", "N"), default=None,
                   help="N frequencies from LO to HI [Hz] instead of --f-Hz")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: CPU count)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786")
    p.add_argument("--scheduler-timeout-s", type=float, default=10.0,
                   help="give up connecting to the scheduler after this long (%(default)s)")
    add_common(p)
    p.set_defaults(func=cmd_table)


def cmd_substrate(args) -> dict:
    one_magnet(args)
    setup = setup_from_args(args)
    spec = magnet_from_args(args)
    contact = contact_from_args(args, setup)
    model, _, ic, timings = compliance_of(args, spec, 0.0)
    eff, chain = chain_on_magnet(setup, contact, ic)
    note = assumption_note(spec)
    result = json_output.substrate(eff, chain, ic, model.ndof, gap_edge_Hz=lower_gap_edge_Hz(chain),
                                   gap_edge_contact_only_Hz=lower_gap_edge_Hz(setup.with_substrate(
                                       Kt_S=contact.shear, Kt_N=contact.normal, Kt_T=contact.torsion)), note=note)
    if args.out:
        write_json(args.out / "substrate.json", result)
        write_json(args.out / "provenance.json",
                   provenance("substrate", dict(magnet_inputs(args), **chain_inputs(args)), timings))
    if not args.json:
        print(f"magnet D = {spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm, shear model {args.shear_model}:")
        print(f"  Kt_S {eff.Kt_S_contact:.4g} -> {eff.Kt_S_eff:.4g} N/m, Kt_N {eff.Kt_N_contact:.4g} -> "
              f"{eff.Kt_N_eff:.4g} N/m, Kt_T {eff.Kt_T_contact:.4g} -> {eff.Kt_T_eff:.4g} N m")
        print(f"  lower sagittal gap edge {result['gap_edge_contact_only_Hz']:.0f} Hz (rigid magnet) -> "
              f"{result['gap_edge_Hz']:.0f} Hz (FEM magnet); measured {paper.MEASURED_GAP_EDGE_HZ:g} Hz")
        if note:
            print(f"note: {note}")
    return result


def _table_frequencies(args) -> tuple:
    if args.f_range_Hz:
        lo, hi, n = args.f_range_Hz
        if not (0 <= lo < hi) or int(n) < 2:
            raise ValueError("--f-range-Hz needs 0 <= LO < HI and N >= 2")
        if n > MAX_FREQUENCIES:
            raise ValueError(f"--f-range-Hz: N must be <= {MAX_FREQUENCIES:d} frequencies, got {n:g}")
        return tuple(np.linspace(lo, hi, int(n)).tolist())
    if len(args.f_Hz) > MAX_FREQUENCIES:
        raise ValueError(f"--f-Hz: at most {MAX_FREQUENCIES:d} frequencies, got {len(args.f_Hz)}")
    if any(not f >= 0 for f in args.f_Hz):
        raise ValueError(f"--f-Hz values must be >= 0, got {min(args.f_Hz):g}")
    return tuple(args.f_Hz)


def cmd_table(args) -> dict:
    if args.out is None:
        raise ValueError("femgran table needs --out DIR")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    positive(args, "scheduler_timeout_s")
    for dest in ("diameters_mm", "heights_mm", "forces_N"):
        bad = [v for v in getattr(args, dest) if not v > 0]
        if bad:
            raise ValueError(f"{option(dest)} values must be > 0, got {bad[0]:g}")
    _, magnet = materials_from_args(args)
    setup = setup_from_args(args)
    freqs = _table_frequencies(args)
    spec = magnet_from_args(args, height=1.0, diameter=1.0)  # the magnet options; the geometries next
    n_geom = len(args.diameters_mm) * len(args.heights_mm)
    if args.scheduler is None:  # a cluster brings its own time; locally: one default solve per geometry per core
        size_guard(args, f"the table of {n_geom} geometries (--diameters-mm x --heights-mm)",
                   seconds=n_geom * SECONDS_PER_FEM_SOLVE / max(1, min(args.workers or os.cpu_count() or 1, n_geom)))
    for D in args.diameters_mm:  # each geometry of the sweep as modes/compliance check theirs
        for H in args.heights_mm:
            check_geometry(args, D * 1e-3, H * 1e-3, d_opt="--diameters-mm", h_opt="--heights-mm")
            g = replace(spec, diameter=D * 1e-3, height=H * 1e-3)
            dof_guard(args, g)
            check_cutoff(g, max(freqs, default=0.0), f"the highest frequency {max(freqs, default=0.0):g} Hz")
    fields = {k: getattr(spec, k) for k in ("material", "support", "glue_thickness", "glue", "element_order",
                                            "resolution", "mesh_size")}
    sweep = SweepSpec(diameters=tuple(d * 1e-3 for d in args.diameters_mm),
                      heights=tuple(h * 1e-3 for h in args.heights_mm), forces=tuple(args.forces_N),
                      shear_models=tuple(args.shear_models), frequencies=freqs, setup=setup, magnet=magnet,
                      elastic_length=args.lambda_um * 1e-6, Kt_S_value=args.Kt_S_N_per_m, magnet_fields=fields)
    t = time.perf_counter()
    rows, sols = substrate_table(sweep, workers=args.workers, scheduler=args.scheduler, progress=not args.json,
                                 scheduler_timeout_s=args.scheduler_timeout_s)
    wall = time.perf_counter() - t
    write_csv(args.out / "substrate_table.csv", TABLE_COLUMNS, rows)
    side = provenance("table", dict(magnet_inputs(args), **chain_inputs(args), diameters_mm=args.diameters_mm,
                                    heights_mm=args.heights_mm, forces_N=args.forces_N,
                                    shear_models=args.shear_models, f_Hz=list(freqs)),
                      {"total": wall, "geometries": [s.wall_s for s in sols]},
                      columns=TABLE_COLUMNS, units=TABLE_UNITS,
                      mesh_and_solver={"resolution": spec.resolution, "element_order": spec.element_order,
                                       "coupling": "face", "modes_cutoff": "2.5 x max frequency",
                                       "per_geometry": [{"D_mm": s.spec.diameter * 1e3, "H_mm": s.spec.height * 1e3,
                                                         "ndof": s.ndof, "n_modes": int(s.compliance.omega.size),
                                                         "mesh_size_mm": s.mesh_size * 1e3,
                                                         "f_flex1_Hz": s.f_flex1_Hz} for s in sols]})
    write_json(args.out / "substrate_table.json", side)  # the table's sidecar (DESIGN §4) ...
    write_json(args.out / "provenance.json", side)  # ... and the provenance every --out folder has
    result = json_output.table(len(rows), len(sols), wall, "substrate_table.csv")
    if not args.json:
        print(f"{len(rows)} rows for {len(sols)} geometries in {wall:.1f} s: substrate_table.csv + .json")
    return result


def _substrate_of(args, setup, f_max: float):
    """None for the rigid magnet, else f -> SubstrateStiffness of the contact on the FEM magnet's C(f)."""
    spec = magnet_from_args(args)  # the magnet options are checked even when the rigid substrate leaves them unused
    if args.substrate == "rigid":
        return None, {}
    check_cutoff(spec, f_max, f"--substrate fem at {f_max:g} Hz")
    model, _, ic, _ = compliance_of(args, spec, f_max)
    return dynamic_substrate(setup, ic), json_output.fem_substrate(model, ic)


def cmd_coupled(args) -> dict:
    if args.nk < 3:
        raise ValueError(f"--nk must be >= 3, got {args.nk}")
    if args.cutoff_factor <= 1:
        raise ValueError(f"--cutoff-factor must be > 1, got {args.cutoff_factor}")
    require(args, "n_modes", lambda v: v >= 1, ">= 1")
    one_magnet(args)
    setup = setup_from_args(args)
    spec = magnet_from_args(args)
    size_guard(args, f"--nk {args.nk}", nbytes=3 * args.nk * (6 + (args.n_modes or 40)) ** 2 * 16.0)
    k = np.linspace(0.0, math.pi / setup.lattice_constant, args.nk)
    f_top = max(float(f.max()) for f in solve_frequencies(bead_chain_cell(setup), k).values())
    cutoff = args.cutoff_factor * f_top
    modal_guard(spec, cutoff, f"--cutoff-factor {args.cutoff_factor:g} x the top band {f_top:.4g} Hz",
                lambda f: f"--cutoff-factor must stay below {f / f_top:.3g} here")
    sol = solve_magnet(spec, cutoff, n_modes=args.n_modes, reduce_cutoff_Hz=None if args.n_modes else cutoff,
                       backend=args.backend)
    red = sol.reduced
    planes = planes_of(args)
    disp = analyse_dispersion(coupled_cell(setup, red), nk=args.nk, planes=planes)
    part = magnet_participation(disp.bands)
    note = assumption_note(spec)
    result = json_output.coupled(disp, setup, planes, part, spec, red, sol.f_flex1_Hz, note)
    if args.out:
        write_csv(args.out / "coupled_dispersion.csv", COUPLED_COLUMNS, coupled_rows(disp, part, planes))
        save_figure(coupled_figure(disp, part, planes, sol.f_flex1_Hz, ""), args.out / "coupled_dispersion.png")
        write_json(args.out / "provenance.json",
                   provenance("coupled", dict(chain_inputs(args), **magnet_inputs(args)), result=result["magnet"]))
    if not args.json:
        print(f"bead chain on the FEM magnet D = {spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm "
              f"({red.n_modes} modes, first flexural {sol.f_flex1_Hz:.0f} Hz)")
        for p in planes:
            print(f"{p}: gaps (Hz) " + (", ".join(f"[{lo:.0f}, {hi:.0f}]" for lo, hi in disp.gaps[p]) or "none"))
        if note:
            print(f"note: {note}")
    return result


def cmd_complex_bands(args) -> dict:
    one_magnet(args)
    setup = setup_from_args(args)
    f = frequencies(args, np.linspace(100.0, 15000.0, 150))
    size_guard(args, f"{f.size} frequencies", seconds=2e-4 * f.size)  # ~0.2 ms per frequency (12 x 12 eig)
    sub, info = _substrate_of(args, setup, float(f.max()))
    cb = complex_bands(setup, f, substrate=sub)
    result = json_output.complex_bands(f.tolist(), cb, info)
    if args.out:
        rows = [(fi, float(z.real), float(z.imag)) for fi, kk in zip(f, cb.k_pi_over_a()) for z in kk]
        write_csv(args.out / "complex_bands.csv", ["f_Hz", "re_k_pi_over_a", "im_k_pi_over_a"], rows)
        axes = plot_complex_bands(cb, gaps=analyse_dispersion(bead_chain_cell(setup)).gaps_overall
                                  if sub is None else ())
        axes[0].figure.suptitle("complex bands (both planes)")
        save_figure(axes[0].figure, args.out / "complex_bands.png")
        write_json(args.out / "provenance.json", provenance("complex-bands", chain_inputs(args)))
    if not args.json:
        for fi, kk in list(zip(f, cb.k_pi_over_a()))[:: max(1, len(f) // 20)]:
            prop = sorted(float(z.real) for z in kk if abs(z.imag) < 1e-6)
            att = min(float(z.imag) for z in kk) * math.pi
            print(f"{fi:9.1f} Hz: propagating k/(pi/a) {prop or '-'}; least attenuation {att:.3g} Np/cell")
    return result


def cmd_chain(args) -> dict:
    if args.beads < 1:
        raise ValueError(f"--beads must be >= 1, got {args.beads}")
    require(args, "loss_factor", lambda v: 0 <= v <= LOSS_FACTOR_MAX,
            f"in [0, {LOSS_FACTOR_MAX:g}] {LOSS_FACTOR_REASON}")
    one_magnet(args)
    setup = setup_from_args(args)
    f = frequencies(args, np.linspace(100.0, 15000.0, 1500))
    n = 6 * args.beads  # one dense complex solve of n unknowns per frequency
    size_guard(args, f"--beads {args.beads} at {f.size} frequencies", nbytes=2 * 16.0 * n * n,
               seconds=f.size * (n**3 / 3 + n * n) / 2e9)
    sub, info = _substrate_of(args, setup, float(f.max()))

    def spectrum(n):
        return finite_chain_spectrum(setup, n, f, drive=args.drive, loss_factor=args.loss_factor, substrate=sub,
                                     drive_kind=args.drive_kind)

    sp = spectrum(args.beads)
    plane = "horizontal" if args.drive == "z" else "sagittal"
    disp = analyse_dispersion(bead_chain_cell(setup), planes=[plane])
    gaps = disp.gaps[plane]
    unit = json_output.velocity_unit(args.drive_kind)
    result = json_output.chain(f.tolist(), sp, gaps, plane, args.drive_kind, info)
    if args.out:
        # the paper's layout: dispersion of the drive's plane beside the 5- and 15-bead spectra
        spectra = [sp if nb == args.beads else spectrum(nb) for nb in (5, 15)]
        save_figure(paper_layout_figure(disp, {plane: spectra}), args.out / "paper_layout.png")
        write_csv(args.out / "chain_spectrum.csv", ["f_Hz", "v_x", "v_y", "v_z"],
                  [(float(fi), *(float(sp.velocity[a][i]) for a in "xyz")) for i, fi in enumerate(f)])
        save_figure(chain_spectrum_figure(sp, gaps, unit), args.out / "chain_spectrum.png")
        write_json(args.out / "provenance.json", provenance("chain", dict(chain_inputs(args), beads=args.beads,
                                                                          drive=args.drive)))
    if not args.json:
        print(f"{args.beads} beads, drive {args.drive}: predicted {plane} gaps "
              + ", ".join(f"[{lo:.0f}, {hi:.0f}]" for lo, hi in gaps) + " Hz")
        for a in "xyz":
            v = sp.velocity[a]
            print(f"  v_{a}: max {v.max():.3e} at {f[v.argmax()]:.0f} Hz, min {v.min():.3e} at {f[v.argmin()]:.0f} Hz")
    return result
