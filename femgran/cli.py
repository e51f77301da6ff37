"""The ``femgran`` command line: a thin layer over the library.

Every subcommand takes ``--json`` (one JSON object on stdout, nothing else) and
``--out DIR`` (tables, figures and ``provenance.json`` written there, each file
atomically). Bad input: one line on stderr and exit code 2; a failed
computation: exit code 1; a traceback only with ``--debug``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["main", "build_parser"]

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message and exit code 2."""

    def error(self, message):  # noqa: D401 - argparse API
        raise _UsageError(f"{self.prog}: {message}")


class _UsageError(Exception):
    pass


# ----------------------------------------------------------------------------- options


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout, nothing else")
    p.add_argument("--out", metavar="DIR", type=Path, help="write tables, figures and provenance.json here")
    p.add_argument("--debug", action="store_true", help="show tracebacks")


def _add_chain_options(p: argparse.ArgumentParser) -> None:
    from .contact import PAPER_BEAD_DIAMETER_M, PAPER_F0_N, PAPER_F_N, PAPER_LAMBDA_M
    from .materials import NDFEB, STEEL_440C

    g = p.add_argument_group("chain (defaults: the paper's setup)")
    g.add_argument("--F0-N", type=float, default=PAPER_F0_N, help="bead-bead static force [N] (%(default)s)")
    g.add_argument("--F-N", type=float, default=PAPER_F_N, help="bead-magnet static force [N] (%(default)s)")
    g.add_argument("--bead-diameter-mm", type=float, default=PAPER_BEAD_DIAMETER_M * 1e3,
                   help="bead diameter [mm] (%(default)s)")
    g.add_argument("--bead-E-GPa", type=float, default=STEEL_440C.E / 1e9, help="bead Young's modulus [GPa]")
    g.add_argument("--bead-nu", type=float, default=STEEL_440C.nu, help="bead Poisson's ratio")
    g.add_argument("--bead-rho-kg-m3", type=float, default=STEEL_440C.rho, help="bead density [kg/m^3]")
    g.add_argument("--magnet-E-GPa", type=float, default=NDFEB.E / 1e9, help="magnet Young's modulus [GPa]")
    g.add_argument("--magnet-nu", type=float, default=NDFEB.nu, help="magnet Poisson's ratio")
    g.add_argument("--magnet-rho-kg-m3", type=float, default=NDFEB.rho, help="magnet density [kg/m^3]")
    g.add_argument("--p", type=float, default=2.5, help="mass distribution p = m R^2 / I (%(default)s)")
    g.add_argument("--shear-model", choices=("hertz", "rough"), default="hertz",
                   help="bead-magnet shear stiffness: Mindlin, or rough contact F/lambda")
    g.add_argument("--lambda-um", type=float, default=PAPER_LAMBDA_M * 1e6,
                   help="elastic length lambda of the rough model [um] (%(default)s)")
    g.add_argument("--Kt-S-N-per-m", type=float, default=None,
                   help="bead-magnet shear stiffness [N/m] given directly")
    g.add_argument("--eta2", type=float, default=None, help="bead-magnet shear stiffness as eta2 = Kt_S / K_S")


def _materials(args):
    from .materials import Material

    bead = Material(E=args.bead_E_GPa * 1e9, nu=args.bead_nu, rho=args.bead_rho_kg_m3, name="bead")
    magnet = Material(E=args.magnet_E_GPa * 1e9, nu=args.magnet_nu, rho=args.magnet_rho_kg_m3, name="magnet")
    return bead, magnet


def setup_from_args(args):
    """The :class:`~femgran.contact.ChainSetup` described by the chain options."""
    from .contact import paper_setup

    if args.Kt_S_N_per_m is not None and args.eta2 is not None:
        raise ValueError("give either --Kt-S-N-per-m or --eta2, not both")
    bead, magnet = _materials(args)
    setup = paper_setup(
        F0=args.F0_N, F=args.F_N, bead_diameter=args.bead_diameter_mm * 1e-3, bead=bead, magnet=magnet,
        p=args.p, shear_model=args.shear_model, elastic_length=args.lambda_um * 1e-6,
        Kt_S=args.Kt_S_N_per_m,
    )
    if args.eta2 is not None:
        setup = setup.with_eta2(args.eta2)
    return setup


def _chain_inputs(args) -> dict:
    keys = ("F0_N", "F_N", "bead_diameter_mm", "bead_E_GPa", "bead_nu", "bead_rho_kg_m3", "magnet_E_GPa",
            "magnet_nu", "magnet_rho_kg_m3", "p", "shear_model", "lambda_um", "Kt_S_N_per_m", "eta2")
    out = {k: getattr(args, k) for k in keys if hasattr(args, k)}
    if hasattr(args, "substrate_shear_model"):
        out["shear_model"] = args.substrate_shear_model
    return out


# ----------------------------------------------------------------------------- commands


def _cmd_stiffness(args) -> dict:
    setup = setup_from_args(args)
    result = setup.as_dict()
    if args.out:
        from ._io import provenance, write_csv, write_json

        units = {"K_N": "N/m", "K_S": "N/m", "K_T": "N*m", "Kt_N": "N/m", "Kt_S": "N/m", "Kt_T": "N*m",
                 "f0_Hz": "Hz", "mass_kg": "kg"}
        write_csv(args.out / "stiffness.csv", ["quantity", "value", "unit"],
                  [(k, float(v), units.get(k, "1")) for k, v in result.items()])
        write_json(args.out / "provenance.json", provenance("stiffness", _chain_inputs(args), result=result))
    if not args.json:
        lines = [f"{'quantity':>8}  value"]
        for k, v in result.items():
            lines.append(f"{k:>8}  {v:.4g}")
        print("\n".join(lines))
    return result


def _dispersion_json(disp, setup, planes) -> dict:
    out = {"f0_Hz": setup.f0_Hz, "planes": {}}
    for p in planes:
        b = disp.bands.in_plane(p)
        out["planes"][p] = {
            "k_pi_over_a": b.k_pi_over_a.tolist(),
            "f_Hz": b.frequencies.T.tolist(),
            "gaps_Hz": [[float(lo), float(hi)] for lo, hi in disp.gaps[p]],
            "zgv": [{"band": z.band, "k_pi_over_a": z.k_pi_over_a, "f_Hz": z.f_Hz} for z in disp.zgv[p]],
        }
    return out


def _write_dispersion_outputs(out: Path, disp, planes, title, command, inputs, timings):
    from ._io import provenance, write_csv, write_json
    from .plots import dispersion_figure, save_figure

    b = disp.bands
    rows = []
    for p in planes:
        bp = b.in_plane(p)
        dom = bp.dominant_dof()
        for j in range(bp.frequencies.shape[1]):
            for i in range(bp.k.size):
                rows.append((p, j, float(bp.k_pi_over_a[i]), float(bp.k[i]), float(bp.frequencies[i, j]),
                             float(bp.group_velocity[i, j]), bp.dof_labels[dom[i, j]].split(":")[-1]))
    write_csv(out / "dispersion.csv",
              ["plane", "band", "k_pi_over_a", "k_rad_per_m", "f_Hz", "group_velocity_m_per_s", "dominant_dof"],
              rows)
    t = time.perf_counter()
    save_figure(dispersion_figure(disp, planes, title), out / "dispersion.png")
    timings["plot"] = time.perf_counter() - t
    write_json(out / "provenance.json", provenance(command, inputs, timings))


def _cmd_dispersion(args) -> dict:
    from .lattice import analyse_dispersion, bead_chain_cell

    if args.nk < 3:
        raise ValueError(f"--nk must be >= 3, got {args.nk}")
    setup = setup_from_args(args)
    planes = ["sagittal", "horizontal"] if args.plane == "both" else [args.plane]
    t = time.perf_counter()
    disp = analyse_dispersion(bead_chain_cell(setup), nk=args.nk, planes=planes)
    timings = {"solve": time.perf_counter() - t}
    result = _dispersion_json(disp, setup, planes)
    if args.out:
        inputs = dict(_chain_inputs(args), plane=args.plane, nk=args.nk)
        title = f"rigid substrate, K̃_S = {setup.Kt_S:.3g} N/m (η2 = {setup.eta2:.3g})"
        _write_dispersion_outputs(args.out, disp, planes, title, "dispersion", inputs, timings)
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


def _cmd_fit_shear(args) -> dict:
    from .lattice import fit_substrate_shear, lower_gap_edge_Hz

    setup = setup_from_args(args)
    kts = fit_substrate_shear(args.gap_edge_Hz, setup)
    fitted = setup.with_substrate(Kt_S=kts)
    result = {"Kt_S": kts, "eta2": fitted.eta2, "gap_edge_Hz": lower_gap_edge_Hz(fitted)}
    if args.out:
        from ._io import provenance, write_json

        write_json(args.out / "fit_shear.json", result)
        write_json(args.out / "provenance.json",
                   provenance("fit-shear", dict(_chain_inputs(args), gap_edge_Hz=args.gap_edge_Hz), result=result))
    if not args.json:
        print(f"Kt_S = {kts:.4g} N/m (eta2 = {fitted.eta2:.4g}) gives a lower sagittal gap edge of "
              f"{result['gap_edge_Hz']:.2f} Hz (target {args.gap_edge_Hz:g} Hz)")
    return result


def _add_magnet_options(p: argparse.ArgumentParser, geometry: bool = True) -> None:
    from .fem.magnet import DEFAULT_DIAMETER_M, TALL_HEIGHT_M
    from .materials import NDFEB

    g = p.add_argument_group("magnet (default: the tall preset, D = 10 mm assumed)")
    if geometry:
        g.add_argument("--diameter-mm", type=float, default=DEFAULT_DIAMETER_M * 1e3,
                       help="magnet diameter [mm] (%(default)s; the paper gives none)")
        g.add_argument("--height-mm", type=float, default=TALL_HEIGHT_M * 1e3,
                       help="magnet height [mm] (%(default)s: first flexural mode at 3.4 kHz)")
    g.add_argument("--order", type=int, choices=(1, 2), default=2, help="element order (P2 default)")
    g.add_argument("--mesh-size-mm", type=float, default=None, help="element size [mm] (default from D, H)")
    g.add_argument("--resolution", choices=("default", "fine"), default="default",
                   help="default mesh settings: f1 to ~1e-3 ('default') or ~1e-4 ('fine')")
    g.add_argument("--E-GPa", type=float, default=NDFEB.E / 1e9, help="magnet Young's modulus [GPa]")
    g.add_argument("--nu", type=float, default=NDFEB.nu, help="magnet Poisson's ratio")
    g.add_argument("--rho-kg-m3", type=float, default=NDFEB.rho, help="magnet density [kg/m^3]")
    g.add_argument("--support", choices=("clamped", "glue"), default="clamped",
                   help="clamped base, or a glue layer clamped at its bottom")
    g.add_argument("--glue-thickness-um", type=float, default=100.0, help="glue thickness [um] (%(default)s)")
    g.add_argument("--glue-E-GPa", type=float, default=3.0, help="glue Young's modulus [GPa] (%(default)s)")
    g.add_argument("--glue-nu", type=float, default=0.35, help="glue Poisson's ratio (%(default)s)")
    g.add_argument("--glue-rho-kg-m3", type=float, default=1200.0, help="glue density [kg/m^3] (%(default)s)")
    g.add_argument("--backend", default="auto", help="sparse factorisation: auto, pardiso, cholmod, superlu")


def magnet_from_args(args, height=None, diameter=None):
    """The :class:`~femgran.fem.magnet.MagnetSpec` described by the magnet options."""
    from .fem.magnet import MagnetSpec
    from .materials import Material

    mat = Material(E=args.E_GPa * 1e9, nu=args.nu, rho=args.rho_kg_m3, name="magnet")
    glue = Material(E=args.glue_E_GPa * 1e9, nu=args.glue_nu, rho=args.glue_rho_kg_m3, name="glue")
    if args.glue_thickness_um <= 0:
        raise ValueError(f"--glue-thickness-um must be > 0, got {args.glue_thickness_um}")
    if args.mesh_size_mm is not None and args.mesh_size_mm <= 0:
        raise ValueError(f"--mesh-size-mm must be > 0, got {args.mesh_size_mm}")
    H = height if height is not None else args.height_mm * 1e-3
    D = diameter if diameter is not None else args.diameter_mm * 1e-3
    return MagnetSpec(diameter=D, height=H, material=mat, support=args.support,
                      glue_thickness=args.glue_thickness_um * 1e-6, glue=glue,
                      mesh_size=None if args.mesh_size_mm is None else args.mesh_size_mm * 1e-3,
                      element_order=args.order, resolution=args.resolution)


def _magnet_inputs(args) -> dict:
    keys = ("diameter_mm", "height_mm", "order", "mesh_size_mm", "resolution", "E_GPa", "nu", "rho_kg_m3",
            "support", "glue_thickness_um", "glue_E_GPa", "glue_nu", "glue_rho_kg_m3", "backend")
    return {k: getattr(args, k) for k in keys if hasattr(args, k)}


def _assumption_note(spec) -> str | None:
    from .fem.magnet import DEFAULT_DIAMETER_M

    if abs(spec.diameter - DEFAULT_DIAMETER_M) < 1e-12:
        return "magnet diameter D = 10 mm is an assumption: the paper does not give it"
    return None


def _cmd_modes(args) -> dict:
    from dataclasses import replace

    from .fem.magnet import PAPER_SHORT_FLEX1_HZ, PAPER_TALL_FLEX1_HZ, build_magnet
    from .fem.modes import solve_modes

    if args.n < 1:
        raise ValueError(f"--n must be >= 1, got {args.n}")
    spec = magnet_from_args(args)
    model, timings = build_magnet(spec)
    t = time.perf_counter()
    modes = solve_modes(model, args.n, backend=args.backend)
    timings["solve"] = time.perf_counter() - t
    h = spec.cylinder().mesh_size
    result = {
        "modes": [{"f_Hz": r["f_Hz"], "kind": r["kind"], "polarisation": r["polarisation"],
                   "residual": r["residual"]} for r in modes.records()],
        "ndof": model.ndof,
        "mesh": dict(model.mesh.summary(), size_mm=h * 1e3),
        "timings_s": timings,
        "backend": modes.backend,
        "orthogonality_error": modes.orthogonality_error,
    }
    try:
        i1 = modes.first("flexural")
        f1 = float(modes.frequencies[i1])
        result["f_flex1_Hz"] = f1
    except ValueError:
        f1 = None
    if f1 is not None and args.error_estimate:
        # a coarser solve (h * 1.5) and the observed P2 rate p ~ 2 of the study in docs/validation.md
        try:
            coarse = replace(spec, mesh_size=1.5 * h)
        except ValueError:  # 1.5 h no longer fits in the body: no estimate
            coarse = None
        if coarse is not None:
            cm, _ = build_magnet(coarse)
            cmodes = solve_modes(cm, min(args.n, 4), backend=args.backend)
            fc = float(cmodes.frequencies[cmodes.first("flexural")])
            result["f_flex1_error_estimate_rel"] = abs(f1 - fc) / (1.5**2 - 1) / f1
    note = _assumption_note(spec)
    if note:
        result["note"] = note
    result["paper_f_flex1_Hz"] = {"tall": PAPER_TALL_FLEX1_HZ, "short_4mm": PAPER_SHORT_FLEX1_HZ}
    if args.out:
        from ._io import provenance, write_csv, write_json
        from .fem.render import render_mode_png, write_mode_vtu

        rows = [(i, r["f_Hz"], r["kind"], r["polarisation"] or "", r["residual"]) for i, r in enumerate(result["modes"])]
        write_csv(args.out / "modes.csv", ["mode", "f_Hz", "kind", "polarisation", "residual"], rows)
        for i, r in enumerate(result["modes"]):
            write_mode_vtu(model, modes.shapes[:, i], args.out / f"mode_{i:02d}.vtu")
            render_mode_png(model, modes.shapes[:, i], args.out / f"mode_{i:02d}.png",
                            title=f"mode {i}: {r['f_Hz']:.1f} Hz, {r['kind']} {r['polarisation'] or ''}")
        write_json(args.out / "provenance.json", provenance("modes", _magnet_inputs(args), timings, result=result))
    if not args.json:
        print(f"magnet D = {spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm, {spec.support}; "
              f"P{spec.element_order}, {model.ndof} DOF, h = {h * 1e3:.3g} mm")
        for i, r in enumerate(result["modes"]):
            print(f"  {i:2d}  {r['f_Hz']:12.2f} Hz  {r['kind']:<10} {r['polarisation'] or '':<6} "
                  f"residual {r['residual']:.1e}")
        if "f_flex1_error_estimate_rel" in result:
            print(f"first flexural {f1:.2f} Hz, estimated discretisation error "
                  f"{result['f_flex1_error_estimate_rel']:.1e} (paper: 3.4 kHz tall, 22.7 kHz for 4 mm)")
        if note:
            print(f"note: {note}")
    return result


def _cmd_calibrate(args) -> dict:
    from .fem.magnet import calibrate_height

    spec = magnet_from_args(args, height=1.0)
    fields = {k: getattr(spec, k) for k in ("material", "support", "glue_thickness", "glue", "element_order",
                                            "resolution")}
    H, f = calibrate_height(args.target_f_Hz, spec.diameter, **fields)
    result = {"height_mm": H * 1e3, "f_Hz": f}
    note = _assumption_note(spec)
    if note:
        result["note"] = note
    if args.out:
        from ._io import provenance, write_json

        write_json(args.out / "provenance.json",
                   provenance("calibrate", dict(_magnet_inputs(args), target_f_Hz=args.target_f_Hz), result=result))
    if not args.json:
        print(f"H = {H * 1e3:.4f} mm gives a first flexural mode at {f:.2f} Hz (target {args.target_f_Hz:g} Hz)")
    return result


def _cmd_convergence(args) -> dict:
    from .fem.convergence import convergence_study, plot_convergence

    spec = magnet_from_args(args)
    orders = tuple(sorted(set(args.orders)))
    study = convergence_study(spec, orders=orders, factors=tuple(args.factors), progress=not args.json)
    result = study.as_dict()
    if args.out:
        from matplotlib.figure import Figure

        from ._io import provenance, write_csv, write_json
        from .plots import save_figure

        rows = []
        for lv in study.levels:
            for kind, f in lv.f_Hz.items():
                err = study.error(lv, kind) if kind in study.reference_Hz else ""
                ex = study.error(lv, kind, "exact") if kind in study.exact_Hz else ""
                rows.append((lv.element_order, lv.mesh_size * 1e3, lv.ndof, lv.wall_s["total"], kind, f, err, ex))
        write_csv(args.out / "convergence.csv", ["order", "size_mm", "ndof", "wall_s", "kind", "f_Hz",
                                                "error_rel_richardson", "error_rel_exact"], rows)
        fig = Figure(figsize=(6.5, 4.8), layout="constrained")
        plot_convergence(study, fig.add_subplot())
        fig.suptitle(f"D = {spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm")
        save_figure(fig, args.out / "convergence.png")
        write_json(args.out / "provenance.json", provenance("convergence", _magnet_inputs(args), result=result))
    if not args.json:
        print(f"{'order':>5} {'h_mm':>7} {'ndof':>8} {'wall_s':>7}  " + "  ".join(f"{k:>22}" for k in study.reference_Hz))
        for lv in study.levels:
            cells = []
            for k in study.reference_Hz:
                cells.append(f"{lv.f_Hz[k]:12.3f} ({study.error(lv, k):.1e})" if k in lv.f_Hz else " " * 22)
            print(f"{lv.element_order:>5} {lv.mesh_size * 1e3:7.3f} {lv.ndof:8d} {lv.wall_s['total']:7.2f}  "
                  + "  ".join(cells))
        print("reference (Richardson, P2): " + ", ".join(f"{k} {v:.3f} Hz (rate {study.rate[k]:.2f})"
                                                        for k, v in study.reference_Hz.items()))
        if study.exact_Hz:
            print(f"exact torsional: {study.exact_Hz['torsional']:.3f} Hz")
    return result


def _compliance_for(args, spec, f_max):
    """Model, modes up to 2.5 f_max (exact pairs) and the interface compliance."""
    from .fem.compliance import interface_compliance
    from .fem.magnet import build_magnet
    from .fem.modes import solve_modes_up_to

    definition = getattr(args, "definition", "face")
    a_p = getattr(args, "patch_radius_mm", None)
    if definition == "patch":
        from dataclasses import replace

        # the patch load must be resolved: its circle imprinted in the mesh, elements of a_p / 8
        # within 1.25 a_p growing at slope 0.3 (the settings of tests/test_compliance.py)
        spec = replace(spec, refine_radius=1.25e-3 * a_p, refine_size=a_p * 1e-3 / 8, refine_growth=0.3,
                       patch_radius=a_p * 1e-3)
    model, timings = build_magnet(spec)
    t = time.perf_counter()
    modes = None
    if f_max > 0:
        modes = solve_modes_up_to(model, 2.5 * f_max, classify=False, backend=args.backend)
    ic = interface_compliance(model, modes, definition=definition,
                              patch_radius=None if a_p is None else a_p * 1e-3, backend=args.backend)
    timings["solve"] = time.perf_counter() - t
    return model, modes, ic, timings


def _cmd_compliance(args) -> dict:
    spec = magnet_from_args(args)
    freqs = list(args.f_Hz or [])
    if any(not (f >= 0) for f in freqs):
        raise ValueError("--f-Hz values must be >= 0")
    if args.definition == "patch" and args.patch_radius_mm is None:
        raise ValueError("--definition patch needs --patch-radius-mm")
    model, modes, ic, timings = _compliance_for(args, spec, max(freqs, default=0.0))
    C = ic.matrix
    result = {"definition": args.definition, **{k: float(v) for k, v in ic.diagonal(C).items()},
              "matrix": C.tolist(), "offdiagonal_rel": ic.offdiagonal_rel(),
              "interface_dofs": ["u_x", "u_y", "u_z", "theta_y"], "ndof": model.ndof, "timings_s": timings}
    if args.definition == "patch":
        result["patch_radius_mm"] = args.patch_radius_mm
    if freqs:
        Cd = ic.dynamic(freqs)
        result["dynamic"] = [dict(f_Hz=f, **{k: float(v) for k, v in ic.diagonal(c).items()})
                             for f, c in zip(freqs, Cd)]
        result["dynamic_valid_below_Hz"] = ic.valid_below_Hz
        result["n_modes"] = int(ic.omega.size)
    if args.out:
        from ._io import provenance, write_json

        write_json(args.out / "compliance.json", result)
        write_json(args.out / "provenance.json", provenance("compliance", _magnet_inputs(args), timings))
    if not args.json:
        print(f"{args.definition} compliance of D = {spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm:")
        print(f"  lateral {result['lateral_m_per_N']:.4e} m/N, axial {result['axial_m_per_N']:.4e} m/N, "
              f"twist {result['twist_rad_per_Nm']:.4e} rad/(N m); off-diagonal {result['offdiagonal_rel']:.1e}")
        for d in result.get("dynamic", []):
            print(f"  {d['f_Hz']:10.1f} Hz: lateral {d['lateral_m_per_N']:.4e}, axial {d['axial_m_per_N']:.4e}, "
                  f"twist {d['twist_rad_per_Nm']:.4e}")
    return result


def _contact_for(args, setup, F=None):
    """Contact stiffnesses (Kt_S by the chosen model) at bead-magnet force F."""
    from .contact import hertz_sphere_on_flat, rough_shear_stiffness

    bead, magnet = _materials(args)
    F = args.F_N if F is None else F
    c = hertz_sphere_on_flat(F, setup.radius, bead, magnet)
    model = args.substrate_shear_model
    if model == "hertz":
        kts = c.shear
    elif model == "rough":
        kts = rough_shear_stiffness(F, args.lambda_um * 1e-6)
    else:
        if args.Kt_S_N_per_m is None:
            raise ValueError("--shear-model value needs --Kt-S-N-per-m")
        kts = args.Kt_S_N_per_m
    return kts, c.normal, c.torsion


def _cmd_substrate(args) -> dict:
    from .lattice import lower_gap_edge_Hz
    from .substrate import chain_on_magnet

    setup = setup_from_args(_without_value_model(args))
    spec = magnet_from_args(args)
    kts, ktn, ktt = _contact_for(args, setup)
    model, _, ic, timings = _compliance_for(args, spec, 0.0)
    d = ic.diagonal(ic.matrix)
    eff, chain = chain_on_magnet(setup, kts, ktn, ktt, d)
    result = {"Kt_S_contact": eff.Kt_S_contact, "Kt_S_eff": eff.Kt_S_eff, "Kt_N_contact": eff.Kt_N_contact,
              "Kt_N_eff": eff.Kt_N_eff, "Kt_T_contact": eff.Kt_T_contact, "Kt_T_eff": eff.Kt_T_eff,
              "eta2_eff": chain.eta2, "gap_edge_Hz": lower_gap_edge_Hz(chain),
              "gap_edge_contact_only_Hz": lower_gap_edge_Hz(setup.with_substrate(Kt_S=kts, Kt_N=ktn, Kt_T=ktt)),
              "measured_gap_edge_Hz": 1870.0, "compliance": d, "ndof": model.ndof}
    note = _assumption_note(spec)
    if note:
        result["note"] = note
    if args.out:
        from ._io import provenance, write_json

        write_json(args.out / "substrate.json", result)
        write_json(args.out / "provenance.json",
                   provenance("substrate", dict(_magnet_inputs(args), **_chain_inputs(args)), timings))
    if not args.json:
        print(f"magnet D = {spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm, shear model "
              f"{args.substrate_shear_model}:")
        print(f"  Kt_S {eff.Kt_S_contact:.4g} -> {eff.Kt_S_eff:.4g} N/m, Kt_N {eff.Kt_N_contact:.4g} -> "
              f"{eff.Kt_N_eff:.4g} N/m, Kt_T {eff.Kt_T_contact:.4g} -> {eff.Kt_T_eff:.4g} N m")
        print(f"  lower sagittal gap edge {result['gap_edge_contact_only_Hz']:.0f} Hz (rigid magnet) -> "
              f"{result['gap_edge_Hz']:.0f} Hz (FEM magnet); measured 1870 Hz")
        if note:
            print(f"note: {note}")
    return result


def _without_value_model(args):
    """The chain options with the substrate shear model mapped onto setup_from_args' choices."""
    ns = argparse.Namespace(**vars(args))
    ns.shear_model = "hertz" if args.substrate_shear_model == "value" else args.substrate_shear_model
    return ns


def _cmd_table(args) -> dict:
    from .fem.sweep import TABLE_COLUMNS, SweepSpec, substrate_table

    if args.out is None:
        raise ValueError("femgran table needs --out DIR")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    bead, magnet = _materials(args)
    setup = setup_from_args(_without_value_model(args))
    if args.f_range_Hz:
        lo, hi, n = args.f_range_Hz
        if not (0 <= lo < hi) or int(n) < 2:
            raise ValueError("--f-range-Hz needs 0 <= LO < HI and N >= 2")
        freqs = tuple(np.linspace(lo, hi, int(n)).tolist())
    else:
        freqs = tuple(args.f_Hz)
    spec = magnet_from_args(args, height=1.0, diameter=1.0)  # validates the magnet options
    fields = {k: getattr(spec, k) for k in ("material", "support", "glue_thickness", "glue", "element_order",
                                            "resolution")}
    sweep = SweepSpec(diameters=tuple(d * 1e-3 for d in args.diameters_mm),
                      heights=tuple(h * 1e-3 for h in args.heights_mm), forces=tuple(args.forces_N),
                      shear_models=tuple(args.shear_models), frequencies=freqs, setup=setup, magnet=magnet,
                      elastic_length=args.lambda_um * 1e-6, Kt_S_value=args.Kt_S_N_per_m, magnet_fields=fields)
    t = time.perf_counter()
    rows, geoms = substrate_table(sweep, workers=args.workers, scheduler=args.scheduler, progress=not args.json,
                                  scheduler_timeout_s=args.scheduler_timeout_s)
    wall = time.perf_counter() - t
    from ._io import provenance, write_csv, write_json

    write_csv(args.out / "substrate_table.csv", TABLE_COLUMNS, rows)
    units = {c: c.rsplit("_", 1)[-1] if "_" in c else "" for c in TABLE_COLUMNS}
    side = provenance("table", dict(_magnet_inputs(args), **_chain_inputs(args), diameters_mm=args.diameters_mm,
                                    heights_mm=args.heights_mm, forces_N=args.forces_N,
                                    shear_models=args.shear_models, f_Hz=list(freqs)),
                      {"total": wall, "geometries": [g.wall_s for g in geoms]},
                      columns=TABLE_COLUMNS, units=units,
                      mesh_and_solver={"resolution": spec.resolution, "element_order": spec.element_order,
                                       "coupling": "face", "modes_cutoff": "2.5 x max frequency",
                                       "per_geometry": [{"D_mm": g.diameter * 1e3, "H_mm": g.height * 1e3,
                                                         "ndof": g.ndof, "n_modes": g.n_modes,
                                                         "f_flex1_Hz": g.f_flex1_Hz} for g in geoms]})
    write_json(args.out / "substrate_table.json", side)
    result = {"rows": len(rows), "geometries": len(geoms), "wall_s": wall, "csv": "substrate_table.csv"}
    if not args.json:
        print(f"{len(rows)} rows for {len(geoms)} geometries in {wall:.1f} s: substrate_table.csv + .json")
    return result


def _frequencies(args, default):
    if getattr(args, "f_range_Hz", None):
        lo, hi, n = args.f_range_Hz
        if not (0 < lo < hi) or int(n) < 1:
            raise ValueError("--f-range-Hz needs 0 < LO < HI and N >= 1")
        return np.linspace(lo, hi, int(n))
    if getattr(args, "f_Hz", None):
        return np.asarray(args.f_Hz, dtype=float)
    return np.asarray(default, dtype=float)


def _substrate_function(args, setup, f_max):
    """None for the rigid magnet, else f -> (Kt_S, Kt_N, Kt_T) of the contact on the FEM magnet."""
    if args.substrate == "rigid":
        return None, {}
    from .substrate import dynamic_substrate

    spec = magnet_from_args(args)
    model, _, ic, timings = _compliance_for(args, spec, f_max)

    def flexibility(f):
        d = ic.diagonal(ic.dynamic([f])[0])  # axisymmetric: one lateral value for x and z
        return d["lateral_m_per_N"], d["axial_m_per_N"], d["lateral_m_per_N"], d["twist_rad_per_Nm"]

    return dynamic_substrate(setup, flexibility), {"magnet_ndof": model.ndof, "magnet_modes": int(ic.omega.size),
                       "valid_below_Hz": ic.valid_below_Hz}


def _reduced_magnet_from_args(args, f_top_Hz):
    """Mesh, solve and reduce the magnet of the options (modes up to ``--cutoff-factor`` x f_top)."""
    from .coupled import reduce_magnet
    from .fem.compliance import interface_compliance
    from .fem.magnet import build_magnet
    from .fem.modes import solve_modes_up_to

    spec = magnet_from_args(args)
    model, timings = build_magnet(spec)
    cutoff = args.cutoff_factor * f_top_Hz
    modes = solve_modes_up_to(model, cutoff, backend=args.backend)
    ic = interface_compliance(model, backend=args.backend)
    red = reduce_magnet(ic, modes, n_modes=args.n_modes, f_cutoff_Hz=None if args.n_modes else cutoff)
    return spec, model, modes, red


def _cmd_coupled(args) -> dict:
    from .coupled import coupled_cell, magnet_participation
    from .lattice import analyse_dispersion, solve_frequencies

    if args.nk < 3:
        raise ValueError(f"--nk must be >= 3, got {args.nk}")
    if args.cutoff_factor <= 1:
        raise ValueError(f"--cutoff-factor must be > 1, got {args.cutoff_factor}")
    setup = setup_from_args(args)
    k = np.linspace(0.0, math.pi / setup.lattice_constant, args.nk)
    f_top = max(float(f.max()) for f in solve_frequencies(coupled_cell(setup, None), k).values())
    spec, model, modes, red = _reduced_magnet_from_args(args, f_top)
    planes = ["sagittal", "horizontal"] if args.plane == "both" else [args.plane]
    disp = analyse_dispersion(coupled_cell(setup, red), nk=args.nk, planes=planes)
    result = _dispersion_json(disp, setup, planes)
    part = magnet_participation(disp.bands)
    for p in planes:
        cols = disp.bands.plane_columns(p)
        result["planes"][p]["magnet_participation"] = part[:, cols].T.tolist()
    result["magnet"] = {"D_mm": spec.diameter * 1e3, "H_mm": spec.height * 1e3, "n_modes": red.n_modes,
                        "modes_Hz": (red.omega / (2 * math.pi)).tolist(), "planes": list(red.planes),
                        "f_flex1_Hz": float(modes.frequencies[modes.first("flexural")])}
    note = _assumption_note(spec)
    if note:
        result["note"] = note
    if args.out:
        from matplotlib.figure import Figure

        from ._io import provenance, write_csv, write_json
        from .plots import plot_participation, save_figure
        from .report import COUPLED_COLUMNS, coupled_rows

        write_csv(args.out / "coupled_dispersion.csv", COUPLED_COLUMNS, coupled_rows(disp, part, planes))
        fig = Figure(figsize=(4.4 * len(planes), 5), layout="constrained")
        for ax, p in zip(fig.subplots(1, len(planes), squeeze=False)[0], planes):
            plot_participation(disp, p, part, ax, f_magnet_Hz=result["magnet"]["f_flex1_Hz"])
        save_figure(fig, args.out / "coupled_dispersion.png")
        write_json(args.out / "provenance.json",
                   provenance("coupled", dict(_chain_inputs(args), **_magnet_inputs(args)), result=result["magnet"]))
    if not args.json:
        print(f"bead chain on the FEM magnet D = {spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm "
              f"({red.n_modes} modes, first flexural {result['magnet']['f_flex1_Hz']:.0f} Hz)")
        for p in planes:
            gaps = ", ".join(f"[{lo:.0f}, {hi:.0f}]" for lo, hi in disp.gaps[p]) or "none"
            print(f"{p}: gaps (Hz) {gaps}")
        if note:
            print(f"note: {note}")
    return result


def _cmd_complex_bands(args) -> dict:
    from .lattice import complex_bands

    setup = setup_from_args(args)
    f = _frequencies(args, np.linspace(100.0, 15000.0, 150))
    sub, info = _substrate_function(args, setup, float(f.max()))
    cb = complex_bands(setup, f, substrate=sub)
    result = {"f_Hz": f.tolist(), "k_pi_over_a": [[[float(z.real), float(z.imag)] for z in kk]
                                                  for kk in cb.k_pi_over_a()], **info}
    if args.out:
        from ._io import provenance, write_csv, write_json

        from .lattice import analyse_dispersion, bead_chain_cell
        from .plots import plot_complex_bands, save_figure

        rows = [(fi, float(z.real), float(z.imag)) for fi, kk in zip(f, cb.k_pi_over_a()) for z in kk]
        write_csv(args.out / "complex_bands.csv", ["f_Hz", "re_k_pi_over_a", "im_k_pi_over_a"], rows)
        axes = plot_complex_bands(cb, gaps=analyse_dispersion(bead_chain_cell(setup)).gaps_overall
                                  if sub is None else ())
        axes[0].figure.suptitle("complex bands (both planes)")
        save_figure(axes[0].figure, args.out / "complex_bands.png")
        write_json(args.out / "provenance.json", provenance("complex-bands", _chain_inputs(args)))
    if not args.json:
        for fi, kk in list(zip(f, cb.k_pi_over_a()))[:: max(1, len(f) // 20)]:
            prop = sorted(float(z.real) for z in kk if abs(z.imag) < 1e-6)
            att = min(float(z.imag) for z in kk) * math.pi
            print(f"{fi:9.1f} Hz: propagating k/(pi/a) {prop or '-'}; least attenuation {att:.3g} Np/cell")
    return result


def _cmd_chain(args) -> dict:
    from .chain import finite_chain_spectrum
    from .lattice import analyse_dispersion, bead_chain_cell

    if args.beads < 1:
        raise ValueError(f"--beads must be >= 1, got {args.beads}")
    if args.loss_factor < 0:
        raise ValueError(f"--loss-factor must be >= 0, got {args.loss_factor}")
    setup = setup_from_args(args)
    f = _frequencies(args, np.linspace(100.0, 15000.0, 1500))
    sub, info = _substrate_function(args, setup, float(f.max()))
    sp = finite_chain_spectrum(setup, args.beads, f, drive=args.drive, loss_factor=args.loss_factor, substrate=sub,
                               drive_kind=args.drive_kind)
    plane = "horizontal" if args.drive == "z" else "sagittal"
    disp = analyse_dispersion(bead_chain_cell(setup), planes=[plane])
    gaps = disp.gaps[plane]
    result = {"f_Hz": f.tolist(), "velocity": {a: v.tolist() for a, v in sp.velocity.items()},
              "gaps_Hz": [[float(lo), float(hi)] for lo, hi in gaps], "plane": plane, "drive_kind": args.drive_kind,
              "velocity_unit": "m/s per N" if args.drive_kind == "force" else "m/s per m", **info}
    if args.out:
        from matplotlib.figure import Figure

        from ._io import provenance, write_csv, write_json
        from .plots import paper_layout_figure, save_figure

        # the paper's layout: dispersion of the drive's plane beside the 5- and 15-bead spectra
        spectra = [sp if nb == args.beads else
                   finite_chain_spectrum(setup, nb, f, drive=args.drive, loss_factor=args.loss_factor,
                                         substrate=sub, drive_kind=args.drive_kind) for nb in (5, 15)]
        save_figure(paper_layout_figure(disp, {plane: spectra}), args.out / "paper_layout.png")
        write_csv(args.out / "chain_spectrum.csv", ["f_Hz", "v_x", "v_y", "v_z"],
                  [(float(fi), *(float(sp.velocity[a][i]) for a in "xyz")) for i, fi in enumerate(f)])
        fig = Figure(figsize=(6, 4), layout="constrained")
        ax = fig.add_subplot()
        for lo, hi in gaps:
            ax.axvspan(lo / 1e3, hi / 1e3, color="0.85")
        for a, c in zip("xyz", ("black", "tab:red", "tab:green")):
            ax.semilogy(f / 1e3, sp.velocity[a], color=c, lw=1, label=f"v_{a}")
        ax.set_xlabel("f (kHz)")
        ax.set_ylabel("|v| of the last bead (" + ("m/s per N" if args.drive_kind == "force" else "m/s per m") + ")")
        ax.set_title(f"{args.beads} beads, drive {args.drive}, loss factor {args.loss_factor:g}")
        ax.legend(fontsize=8)
        save_figure(fig, args.out / "chain_spectrum.png")
        write_json(args.out / "provenance.json", provenance("chain", dict(_chain_inputs(args), beads=args.beads,
                                                                          drive=args.drive)))
    if not args.json:
        print(f"{args.beads} beads, drive {args.drive}: predicted {plane} gaps "
              + ", ".join(f"[{lo:.0f}, {hi:.0f}]" for lo, hi in gaps) + " Hz")
        for a in "xyz":
            v = sp.velocity[a]
            print(f"  v_{a}: max {v.max():.3e} at {f[v.argmax()]:.0f} Hz, min {v.min():.3e} at {f[v.argmin()]:.0f} Hz")
    return result


def _cmd_run(args) -> dict:
    """The study of a scene (default: the paper's): plan, compute what the cache lacks, report."""
    from ._cache import ResultCache
    from .scene import default_scene_path, load_scene
    from .study import hypothesis_json, plan_scene, run_study

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    t0 = time.perf_counter()
    scene = load_scene(args.scene if args.scene is not None else default_scene_path())
    if args.dry_run:
        plan = plan_scene(scene, ResultCache(enabled=not args.no_cache))
        if not args.json:
            print(plan.describe())
        return plan.as_dict()
    from .report import FigureRenderer, write_report

    # the figure helper process starts first: it imports matplotlib while the study runs
    with FigureRenderer(workers=min(2, args.workers or 2)) as renderer:
        cache = ResultCache(enabled=not args.no_cache)
        plan = plan_scene(scene, cache)
        progress = not args.json
        if progress:
            print(plan.describe(), file=sys.stderr, flush=True)
        result = run_study(plan, cache=cache, workers=args.workers, progress=progress)
        if progress:
            print("femgran: writing the report", file=sys.stderr, flush=True)
        write_report(result, args.out, total_s=time.perf_counter() - t0, renderer=renderer)
    out = hypothesis_json(result)
    if not args.json:
        for m in out["magnets"]:
            print(m["verdict"])
        args.epilogue = f"report: {args.final_out / 'report.md'}"
    return out


# ----------------------------------------------------------------------------- entry point


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``femgran`` command."""
    from . import __version__

    parser = _Parser(prog="femgran", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"femgran {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("stiffness", help="Hertz-Mindlin contact stiffnesses and the dimensionless etas")
    _add_chain_options(p)
    _add_common(p)
    p.set_defaults(func=_cmd_stiffness)

    p = sub.add_parser("dispersion", help="rigid-substrate dispersion: bands, gaps, ZGV points")
    _add_chain_options(p)
    p.add_argument("--plane", choices=("sagittal", "horizontal", "both"), default="both")
    p.add_argument("--nk", type=int, default=201, help="k-points over [0, pi/a] (%(default)s)")
    _add_common(p)
    p.set_defaults(func=_cmd_dispersion)

    p = sub.add_parser("fit-shear", help="the substrate shear stiffness giving a measured lower gap edge")
    _add_chain_options(p)
    p.add_argument("--gap-edge-Hz", type=float, default=1870.0,
                   help="measured upper edge of the gap starting at 0 Hz [Hz] (%(default)s)")
    _add_common(p)
    p.set_defaults(func=_cmd_fit_shear)

    p = sub.add_parser("modes", help="elastic eigenmodes of a magnet (gmsh + scikit-fem)")
    _add_magnet_options(p)
    p.add_argument("--n", type=int, default=10, help="number of modes (%(default)s)")
    p.add_argument("--no-error-estimate", dest="error_estimate", action="store_false",
                   help="skip the coarser second solve that estimates f1's discretisation error")
    _add_common(p)
    p.set_defaults(func=_cmd_modes)

    p = sub.add_parser("calibrate", help="the magnet height giving a target first flexural frequency")
    p.add_argument("--target-f-Hz", type=float, default=3400.0, help="target frequency [Hz] (%(default)s)")
    p.add_argument("--diameter-mm", type=float, default=10.0, help="magnet diameter [mm] (%(default)s)")
    _add_magnet_options(p, geometry=False)
    _add_common(p)
    p.set_defaults(func=_cmd_calibrate)

    p = sub.add_parser("convergence", help="error against run time over element orders and mesh sizes")
    _add_magnet_options(p)
    p.add_argument("--orders", type=int, nargs="+", choices=(1, 2), default=[1, 2])
    p.add_argument("--factors", type=float, nargs="+", default=[2.0, 1.5, 1.0, 0.75, 0.56],
                   help="mesh sizes as multiples of the default, coarse to fine")
    _add_common(p)
    p.set_defaults(func=_cmd_convergence)

    p = sub.add_parser("compliance", help="magnet compliance at the contact point (static and C(f))")
    _add_magnet_options(p)
    p.add_argument("--definition", choices=("face", "patch"), default="face")
    p.add_argument("--patch-radius-mm", type=float, default=None, help="patch radius a_p [mm] for 'patch'")
    p.add_argument("--f-Hz", type=float, nargs="+", default=None, help="frequencies for C(f) [Hz]")
    _add_common(p)
    p.set_defaults(func=_cmd_compliance)

    p = sub.add_parser("coupled", help="dispersion of the chain on FEM magnets (bead + reduced magnet cell)")
    _add_chain_options(p)
    _add_magnet_options(p)
    p.add_argument("--plane", choices=("sagittal", "horizontal", "both"), default="both")
    p.add_argument("--nk", type=int, default=201)
    p.add_argument("--n-modes", type=int, default=None, help="retained magnet modes (default: by cut-off)")
    p.add_argument("--cutoff-factor", type=float, default=2.5,
                   help="retain magnet modes up to this multiple of the top band frequency (%(default)s)")
    _add_common(p)
    p.set_defaults(func=_cmd_coupled)

    for name, helptext, func in (
        ("complex-bands", "complex wavenumbers k(f) of the chain: propagating and evanescent waves",
         _cmd_complex_bands),
        ("chain", "finite-chain spectrum: velocity of the last bead, driven at the first", _cmd_chain),
    ):
        p = sub.add_parser(name, help=helptext)
        _add_chain_options(p)
        _add_magnet_options(p)
        p.add_argument("--substrate", choices=("rigid", "fem"), default="rigid",
                       help="rigid magnet (contact springs only) or the FEM magnet's dynamic compliance")
        p.add_argument("--f-Hz", type=float, nargs="+", default=None)
        p.add_argument("--f-range-Hz", type=float, nargs=3, metavar=("LO", "HI", "N"), default=None)
        if name == "chain":
            p.add_argument("--beads", type=int, default=15, help="number of beads (%(default)s)")
            p.add_argument("--drive", choices=("x", "y", "z"), default="x", help="drive direction at bead 1")
            p.add_argument("--drive-kind", choices=("force", "displacement"), default="force",
                           help="a unit force on bead 1, or its prescribed unit displacement (a transducer)")
            p.add_argument("--loss-factor", type=float, default=0.01, help="hysteretic loss factor (%(default)s)")
        _add_common(p)
        p.set_defaults(func=func)

    p = sub.add_parser("run", help="run a study (scene TOML; default: the paper's) and write its report")
    p.add_argument("scene", nargs="?", type=Path, default=None,
                   help="scene file (default: the paper's study, scenes/paper.toml)")
    p.add_argument("--json", action="store_true", help="print the hypothesis numbers as one JSON object")
    p.add_argument("--out", metavar="DIR", type=Path, default=Path("femgran-out"),
                   help="output folder (%(default)s)")
    p.add_argument("--dry-run", action="store_true", help="print the plan (what is reused, what computed) and stop")
    p.add_argument("--no-cache", action="store_true", help="neither read nor write the result cache")
    p.add_argument("--workers", type=int, default=None, help="local processes for the FEM solves (default: CPU count)")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=_cmd_run)

    for name, helptext, func in (
        ("substrate", "effective substrate stiffness of a bead on an FEM magnet, and the gap edge", _cmd_substrate),
        ("table", "substrate-stiffness tables over geometry, force, shear model and frequency", _cmd_table),
    ):
        p = sub.add_parser(name, help=helptext)
        _add_magnet_options(p, geometry=(name == "substrate"))
        _add_chain_options(p)
        # the substrate commands know a third shear model: a given value
        for a in p._actions:
            if a.dest == "shear_model":
                a.choices = ("hertz", "rough", "value")
                a.dest = "substrate_shear_model"
        if name == "table":
            p.add_argument("--diameters-mm", type=float, nargs="+", default=[10.0])
            p.add_argument("--heights-mm", type=float, nargs="+", default=[4.0, 42.94])
            p.add_argument("--forces-N", type=float, nargs="+", default=[10.0])
            p.add_argument("--shear-models", nargs="+", choices=("hertz", "rough", "value"),
                           default=["hertz", "rough"])
            p.add_argument("--f-Hz", type=float, nargs="+", default=[0.0])
            p.add_argument("--f-range-Hz", type=float, nargs=3, metavar=("LO", "HI", "N"), default=None)
            p.add_argument("--workers", type=int, default=None, help="local processes (default: CPU count)")
            p.add_argument("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786")
            p.add_argument("--scheduler-timeout-s", type=float, default=10.0,
                           help="give up connecting to the scheduler after this long (%(default)s)")
        _add_common(p)
        p.set_defaults(func=func)
    return parser


def _finite_floats(args) -> None:
    for k, v in vars(args).items():
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"--{k.replace('_', '-')} must be finite, got {v}")


def _terminate_as_interrupt() -> None:
    """SIGTERM (a killed run) unwinds like Ctrl-C, so staged outputs are removed."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, handler)
    except (ValueError, OSError):  # pragma: no cover - not the main interpreter thread
        pass


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 ok, 1 failed computation, 2 bad input)."""
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)
        _finite_floats(args)
        _terminate_as_interrupt()
        if args.out is not None and not getattr(args, "dry_run", False):
            from ._io import staged_output

            args.final_out = args.out
            with staged_output(args.final_out) as stage:
                args.out = stage
                result = args.func(args)
        else:
            args.out = None
            result = args.func(args)
        if args.json:
            from ._io import to_json

            print(to_json(result))
        elif getattr(args, "epilogue", None):
            print(args.epilogue)
        return 0
    except _UsageError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except ValueError as exc:
        if debug:
            raise
        print(f"femgran: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("femgran: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a failed computation
        if debug:
            raise
        print(f"femgran: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
