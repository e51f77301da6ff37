"""``femgran modes``, ``calibrate``, ``convergence``, ``compliance``: one magnet by finite elements."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from .. import paper
from .._io import provenance, write_csv, write_json
from ..fem.compliance import interface_compliance
from ..fem.elasticity import assemble_elasticity, check_supports, count_dofs, parse_fix
from ..fem.meshing import MESH_UNITS, read_mesh
from ..fem.convergence import convergence_study
from ..fem.export import write_mode_vtu
from ..fem.magnet import build_magnet, calibrate_height
from ..fem.modes import CLASSIFY, solve_modes, solve_modes_up_to
from ..fem.solvers import check_backend
from ..fem.axisymmetric import DEFAULT_SECTION_ORDER, FINE_SECTION_ORDER
from ..limits import ASPECT_RANGE, BYTES_PER_DOF, MAX_FREQUENCIES, MAX_SOLVED_MODES
from ..materials import NDFEB, PRESETS, Material
from ..fem.solution import two_level_error
from ..report.modeshapes import render_mode_png
from ..report.plots import convergence_figure, save_figure
from . import json_output
from ._options import (add_common, add_magnet_options, add_top_options, assumption_note, magnet_from_args,
                       magnet_inputs, body_modal_guard, dof_guard, estimated_dofs, modal_guard, positive, require,
                       size_guard)

__all__ = ["register", "compliance_of"]

#: ``modes --method``: the whole magnet in tetrahedra, or its section by circumferential harmonics.
MODE_METHODS = ("3d", "axisymmetric")


def register(sub) -> None:
    """Add this group's commands to the ``femgran`` subparsers."""
    p = sub.add_parser("modes", help="elastic eigenmodes of a magnet, or of any body given as a mesh (gmsh + scikit-fem)")
    add_magnet_options(p)
    add_mesh_options(p)
    add_top_options(p)
    p.add_argument("--n", type=int, default=10, help="number of modes (%(default)s)")
    p.add_argument("--classify", choices=CLASSIFY, default="auto",
                   help="mode labels: 'auto' (beam labels for a body axisymmetric about one axis -- the "
                        "magnets -- else energy shares: in-plane/out-of-plane for plates), 'beam' (along y), "
                        "'none'; rigid modes are always 'rigid' (%(default)s)")
    p.add_argument("--no-error-estimate", dest="error_estimate", action="store_false",
                   help="skip the coarser second solve that estimates f1's discretisation error (default: estimate it)")
    p.add_argument("--method", choices=MODE_METHODS, default="3d",
                   help="'3d': tetrahedra through the whole magnet (any top, support or --mesh); 'axisymmetric': "
                        "circumferential harmonics on the magnet's meridional section, quads of order "
                        "--section-order graded toward the clamped edge (a free top, clamped or glue support; "
                        "f1 to about 1e-5 in a fraction of the 3D time; --mesh-size-mm sets the quads' size, "
                        "default 1.5 min(D/2, H); --order and --classify unused, no mode shape files) "
                        "(%(default)s)")
    p.add_argument("--section-order", type=int, default=None,
                   help=f"element order p of the axisymmetric section ({DEFAULT_SECTION_ORDER}; "
                        f"{FINE_SECTION_ORDER} with --resolution fine)")
    add_common(p)
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("calibrate", help="the magnet height giving a target first flexural frequency")
    p.add_argument("--target-f-Hz", type=float, default=paper.TALL_FLEX1_HZ,
                   help="target frequency [Hz] (%(default)s)")
    p.add_argument("--diameter-mm", type=float, default=10.0, help="magnet diameter [mm] (%(default)s)")
    add_magnet_options(p, geometry=False)
    add_top_options(p)
    p.add_argument("--method", choices=MODE_METHODS, default="3d",
                   help="how each height's first flexural mode is solved: '3d' (tetrahedra, any top) or "
                        "'axisymmetric' (the section's harmonic 1, a free top: f1 to about 1e-5, each solve in "
                        "a fraction of a second) (%(default)s)")
    p.add_argument("--section-order", type=int, default=None,
                   help=f"element order p of the axisymmetric section ({DEFAULT_SECTION_ORDER}; "
                        f"{FINE_SECTION_ORDER} with --resolution fine)")
    add_common(p)
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("convergence", help="error against run time over element orders and mesh sizes")
    add_magnet_options(p)
    p.add_argument("--orders", type=int, nargs="+", choices=(1, 2), default=[1, 2],
                   help="element orders P1, P2 (%(default)s)")
    p.add_argument("--factors", type=float, nargs="+", default=[2.0, 1.5, 1.0, 0.75, 0.56],
                   help="mesh sizes as multiples of the default, coarse to fine")
    add_common(p)
    p.set_defaults(func=cmd_convergence)

    p = sub.add_parser("compliance", help="magnet compliance at the contact point (static and C(f))")
    add_magnet_options(p)
    add_mesh_options(p)
    p.add_argument("--interface", metavar="GROUP", default=None,
                   help="with --mesh: the surface group (a flat face y = const) whose average motion is the "
                        "interface (u_x, u_y, u_z, theta_y)")
    p.add_argument("--definition", choices=("face", "patch"), default="face",
                   help="interface: the top face's average motion, or a load patch less its half-space part (%(default)s)")
    p.add_argument("--patch-radius-mm", type=float, default=None, help="patch radius a_p [mm] for 'patch'")
    p.add_argument("--f-Hz", type=float, nargs="+", default=None, help="frequencies for C(f) [Hz]")
    add_common(p)
    p.set_defaults(func=cmd_compliance)


def add_mesh_options(p) -> None:
    """--mesh FILE and what a user's mesh needs: its units, supports, one material."""
    g = p.add_argument_group("a body of your own (--mesh): the magnet geometry options are then unused")
    g.add_argument("--mesh", metavar="FILE", default=None,
                   help="a tetrahedral mesh with physical groups (gmsh .msh, or any file meshio reads); "
                        "first or second order (curved P2 kept)")
    g.add_argument("--mesh-units", choices=tuple(MESH_UNITS), default="m",
                   help="length unit of the mesh file's coordinates (%(default)s)")
    g.add_argument("--fix", metavar="GROUP:COMPONENTS", action="append", default=None,
                   help="hold the components (a subset of xyz) of a surface group at zero, e.g. side_x0:yz; "
                        "repeatable; none = a free body")
    g.add_argument("--material", choices=sorted(PRESETS), default=None,
                   help="a named material for every volume group (else --E-GPa, --nu, --rho-kg-m3)")


def _mesh_material(args) -> Material:
    """The one material of a --mesh body: --material, or --E-GPa/--nu/--rho-kg-m3 (not both)."""
    given = [k for k, d in (("E_GPa", NDFEB.E / 1e9), ("nu", NDFEB.nu), ("rho_kg_m3", NDFEB.rho))
             if getattr(args, k) != d]
    if args.material is not None:
        if given:
            raise ValueError(f"--material {args.material} and --{given[0].replace('_', '-')} both set the "
                             "material: give one")
        return PRESETS[args.material]
    positive(args, "E_GPa", "rho_kg_m3")
    require(args, "nu", lambda v: -1 < v < 0.5, "in (-1, 0.5)")
    return Material(E=args.E_GPa * 1e9, nu=args.nu, rho=args.rho_kg_m3, name="material")


def mesh_model(args):
    """The model of --mesh FILE with its --fix supports, every option checked before the assembly.

    Returns (model, timings_s, supports) with supports the checked ``{group: components}``.
    """
    check_backend(args.backend)
    fixes = [parse_fix(t) for t in (args.fix or [])]  # syntax first: before reading the file
    material = _mesh_material(args)
    fix: dict = {}
    for group, comps in fixes:
        fix[group] = "".join(sorted(set(fix.get(group, "")) | set(comps)))
    t0 = time.perf_counter()
    mesh = read_mesh(args.mesh, units=args.mesh_units)
    t1 = time.perf_counter()
    supports = check_supports(mesh, (), fix)
    ndof = count_dofs(mesh, args.order)
    size_guard(args, f"--mesh {args.mesh} at P{args.order}", dofs=ndof, nbytes=BYTES_PER_DOF * ndof)
    n_modes = getattr(args, "n", None)
    if n_modes is not None and n_modes >= 0.5 * ndof:
        raise ValueError(f"--n {n_modes} is more than half the {ndof} DOF of --mesh {args.mesh}: fewer modes, "
                         "or a finer mesh")
    model = assemble_elasticity(mesh, material, element_order=args.order, clamp=(), fix=fix)
    return model, {"mesh": t1 - t0, "assemble": model.timings_s["assemble"]}, supports


def _compliance_frequencies(args) -> list:
    """--f-Hz of ``compliance``: at most MAX_FREQUENCIES, each finite and >= 0 [Hz]."""
    freqs = list(args.f_Hz or [])
    if len(freqs) > MAX_FREQUENCIES:
        raise ValueError(f"--f-Hz: at most {MAX_FREQUENCIES:d} frequencies, got {len(freqs)}")
    return freqs


def _mesh_only(args, *names) -> None:
    """Options that only make sense with --mesh."""
    for n in names:
        if getattr(args, n, None) is not None and args.mesh is None:
            raise ValueError(f"--{n.replace('_', '-')} needs --mesh (the magnet presets use --support)")


def _mesh_summary(model, args, supports) -> dict:
    m = model.mesh
    return dict(m.summary(), file=str(args.mesh), units=args.mesh_units,
                volume_groups=sorted(m.volumes), surface_groups=sorted(m.facets), supports=supports)


def cmd_modes_mesh(args) -> dict:
    """``femgran modes --mesh FILE``: the modes of a user's body."""
    model, timings, supports = mesh_model(args)
    t = time.perf_counter()
    modes = solve_modes(model, args.n, backend=args.backend, classify=args.classify)
    timings["solve"] = time.perf_counter() - t
    timings.update({f"solve_{k}": v for k, v in modes.timings_s.items()})
    result = json_output.modes_mesh(modes, model, _mesh_summary(model, args, supports), timings,
                                    _rotation_residuals(modes))
    if args.out:
        _write_modes_out(args, model, modes, result, dict(mesh=str(args.mesh), mesh_units=args.mesh_units,
                                                          fix=args.fix, order=args.order), timings)
    if not args.json:
        print(f"{args.mesh}: {model.mesh.summary()['elements']} tetrahedra (order {model.mesh.order}), "
              f"P{args.order}, {model.ndof} DOF, supports {supports or 'none (free body)'}; "
              f"classification {modes.classification}")
        for i, r in enumerate(result["modes"]):
            print(f"  {i:2d}  {r['f_Hz']:12.4f} Hz  {r['kind']:<12} {r['polarisation'] or '':<6} "
                  f"residual {r['residual']:.1e}")
    return result


def _write_modes_out(args, model, modes, result, inputs, timings) -> None:
    rows = [(i, r["f_Hz"], r["kind"], r["polarisation"] or "", r["residual"]) for i, r in enumerate(result["modes"])]
    write_csv(args.out / "modes.csv", ["mode", "f_Hz", "kind", "polarisation", "residual"], rows)
    for i, r in enumerate(result["modes"]):
        write_mode_vtu(model, modes.shapes[:, i], args.out / f"mode_{i:02d}.vtu")
        render_mode_png(model, modes.shapes[:, i], args.out / f"mode_{i:02d}.png",
                        title=f"mode {i}: {r['f_Hz']:.1f} Hz, {r['kind']} {r['polarisation'] or ''}")
    write_json(args.out / "provenance.json", provenance("modes", inputs, timings, result=result))


def _f1_error(spec, f1: float, n: int, backend: str) -> float | None:
    """Two-level estimate of f1's error from a solve 1.5x coarser (None if that mesh no longer fits)."""
    try:
        coarse = replace(spec, mesh_size=1.5 * spec.cylinder().mesh_size)
    except ValueError:  # 1.5 h no longer fits in the body: no estimate
        return None
    cm, _ = build_magnet(coarse)
    return two_level_error(f1, solve_modes(cm, min(n, 4), backend=backend).first_flexural_Hz(), 1.5)


def _rotation_residuals(modes) -> list:
    """Per mode, the residual of the rotated (x/z-polarised) vector (None where nothing was rotated)."""
    if modes.unrotated is None:
        return [None] * modes.frequencies.size
    moved = np.any(modes.shapes != modes.unrotated.shapes, axis=0)
    return [float(r) if m else None for r, m in zip(modes.rotation_residuals, moved)]


def cmd_modes(args) -> dict:
    if not 1 <= args.n <= MAX_SOLVED_MODES:
        raise ValueError(f"--n must be in [1, {MAX_SOLVED_MODES}] (one Lanczos solve; split a larger range), "
                         f"got {args.n}")
    if args.method == "axisymmetric":
        return cmd_modes_axisymmetric(args)
    if args.section_order is not None:
        raise ValueError("--section-order is the axisymmetric method's: add --method axisymmetric")
    if args.mesh is not None:
        return cmd_modes_mesh(args)
    _mesh_only(args, "fix", "material")
    spec = magnet_from_args(args)
    ndof = estimated_dofs(spec)
    if args.n >= 0.5 * ndof:  # before meshing: the exact count is checked by solve_modes
        raise ValueError(f"--n {args.n} is more than half the about {ndof:.0f} DOF of this mesh: "
                         "a finer --mesh-size-mm, or fewer modes")
    model, timings = build_magnet(spec)
    t = time.perf_counter()
    # a magnet preset is a cylinder along y: "auto" is the beam classification, exactly
    modes = solve_modes(model, args.n, backend=args.backend, classify="beam" if args.classify == "auto" else args.classify)
    timings["solve"] = time.perf_counter() - t
    h = spec.cylinder().mesh_size
    f1 = modes.first_flexural_Hz() if "flexural" in modes.kinds else None
    err = _f1_error(spec, f1, args.n, args.backend) if f1 is not None and args.error_estimate else None
    note = assumption_note(spec)
    result = json_output.modes_magnet(modes, model, spec, timings, _rotation_residuals(modes),
                                      f_flex1_error_rel=err, note=note)
    if args.out:
        _write_modes_out(args, model, modes, result, magnet_inputs(args), timings)
    if not args.json:
        top = "" if spec.top == "free" else (
            f", top {spec.top} (bead {spec.bead_diameter * 1e3:g} mm, "
            + ("whole face" if spec.bond_radius is None else f"bond radius {spec.bond_radius * 1e3:g} mm") + ")")
        print(f"magnet D = {spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm, {spec.support}{top}; "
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


def cmd_modes_axisymmetric(args) -> dict:
    """``modes --method axisymmetric``: the magnet's lowest modes from its circumferential harmonics."""
    from ..fem.axisymmetric import (
        MAX_SECTION_ORDER, SECTION_BACKEND, axisymmetric_modes, estimated_section_bytes, flexural_error_estimate,
        section_dofs,
    )

    if args.mesh is not None:
        raise ValueError("--method axisymmetric solves the magnet's own cylinder: a --mesh needs --method 3d")
    _mesh_only(args, "fix", "material")
    p = args.section_order
    if p is not None and not 1 <= p <= MAX_SECTION_ORDER:
        raise ValueError(f"--section-order must be in [1, {MAX_SECTION_ORDER}], got {p}")
    spec = magnet_from_args(args, guard=False)  # no 3D mesh: the section's own guard below
    if spec.top != "free":
        raise ValueError(f"--method axisymmetric solves a free top; --top {spec.top} needs --method 3d")
    backend = SECTION_BACKEND if args.backend == "auto" else args.backend
    size = None if args.mesh_size_mm is None else args.mesh_size_mm * 1e-3
    ndof = section_dofs(spec, p, size)
    # the error estimate's order p + 1 is the largest section solved
    priced = (p or (FINE_SECTION_ORDER if spec.resolution == "fine" else DEFAULT_SECTION_ORDER)) + args.error_estimate
    size_guard(args, f"the axisymmetric section of the magnet D = {spec.diameter * 1e3:g} mm, "
                     f"H = {spec.height * 1e3:g} mm ({ndof} DOF per harmonic)",
               nbytes=estimated_section_bytes(spec, priced, size, estimate=True))
    if args.n >= 0.5 * ndof:
        raise ValueError(f"--n {args.n} is more than half the {ndof} DOF of a harmonic of this section: a finer "
                         "--mesh-size-mm or a higher --section-order, or fewer modes")
    t = time.perf_counter()
    modes = axisymmetric_modes(spec, args.n, order=p, size=size, backend=backend)
    timings = dict(modes.timings_s)
    f1 = modes.first_flexural_Hz() if "flexural" in modes.kinds else None
    err = None
    if f1 is not None and args.error_estimate:
        t1 = time.perf_counter()
        err = flexural_error_estimate(spec, modes, size=size, backend=backend)
        timings["error_estimate"] = time.perf_counter() - t1
    timings["total"] = time.perf_counter() - t
    note = assumption_note(spec)
    result = json_output.modes_axisymmetric(modes, spec, timings, backend, f_flex1_error_rel=err, note=note)
    if args.out:
        rows = [(i, r["f_Hz"], r["kind"], r["polarisation"] or "", r["harmonic"], r["residual"])
                for i, r in enumerate(result["modes"])]
        write_csv(args.out / "modes.csv", ["mode", "f_Hz", "kind", "polarisation", "harmonic", "residual"], rows)
        inputs = dict(magnet_inputs(args), method="axisymmetric", section_order=modes.order)
        write_json(args.out / "provenance.json", provenance("modes", inputs, timings, result=result))
    if not args.json:
        print(f"magnet D = {spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm, {spec.support}; axisymmetric "
              f"section, order {modes.order}, {modes.mesh.n_elements} quads, {result['ndof']} DOF per harmonic "
              f"(harmonics 0-{max(modes.ndof)})")
        for i, r in enumerate(result["modes"]):
            print(f"  {i:2d}  {r['f_Hz']:12.2f} Hz  {r['kind']:<10} {r['polarisation'] or '':<6} "
                  f"n = {r['harmonic']:<3d} residual {r['residual']:.1e}")
        if err is not None:
            print(f"first flexural {f1:.2f} Hz, estimated discretisation error {err:.1e} "
                  "(paper: 3.4 kHz tall, 22.7 kHz for 4 mm)")
        if note:
            print(f"note: {note}")
    return result


def cmd_calibrate(args) -> dict:
    spec = magnet_from_args(args, height=1.0)
    if spec.mesh_size is not None:  # even the shortest magnet meshed allows this many DOF
        dof_guard(args, replace(spec, height=max(ASPECT_RANGE[0] * spec.diameter, 2 * spec.mesh_size)))
    fields = {k: getattr(spec, k) for k in ("material", "support", "glue_thickness", "glue", "element_order",
                                            "resolution", "mesh_size", "top", "bond_radius", "bead_diameter")}
    f_flex1 = None
    if args.method == "axisymmetric":
        from ..fem.axisymmetric import MAX_SECTION_ORDER, first_flexural_frequency

        p = args.section_order
        if p is not None and not 1 <= p <= MAX_SECTION_ORDER:
            raise ValueError(f"--section-order must be in [1, {MAX_SECTION_ORDER}], got {p}")
        if spec.top != "free":
            raise ValueError(f"--method axisymmetric solves a free top; --top {spec.top} needs --method 3d")
        size = spec.mesh_size
        f_flex1 = lambda s: first_flexural_frequency(s, order=p, size=size)  # noqa: E731
    elif args.section_order is not None:
        raise ValueError("--section-order is the axisymmetric method's: add --method axisymmetric")
    try:
        H, f = calibrate_height(args.target_f_Hz, spec.diameter, f_flex1=f_flex1, **fields)
    except ValueError as exc:  # the library says "target ...": name the option it came from
        if str(exc).startswith("target"):
            raise ValueError(f"--target-f-Hz {args.target_f_Hz:g}: {exc}") from None
        raise
    result = dict(json_output.calibrate(H, f, assumption_note(spec)), method=args.method)
    if args.out:
        write_json(args.out / "provenance.json",
                   provenance("calibrate", dict(magnet_inputs(args), target_f_Hz=args.target_f_Hz), result=result))
    if not args.json:
        print(f"H = {H * 1e3:.4f} mm gives a first flexural mode at {f:.2f} Hz (target {args.target_f_Hz:g} Hz)")
    return result


def cmd_convergence(args) -> dict:
    spec = magnet_from_args(args)
    h0 = spec.cylinder().mesh_size
    bad = [f for f in args.factors if not 1e-3 <= f <= 10]
    if bad:  # 1e-3 is 1e9 times the default mesh's elements (the DOF guard stops far less); 10 fills no body
        raise ValueError(f"--factors values must be in [0.001, 10] (times the default mesh size), got {bad[0]:g}")
    for f in args.factors:  # the finest level decides
        if math.isfinite(f) and f > 0:
            dof_guard(args, replace(spec, mesh_size=f * h0))
    study = convergence_study(spec, orders=tuple(sorted(set(args.orders))), factors=tuple(args.factors),
                              progress=not args.json)
    result = json_output.convergence(study)
    if args.out:
        rows = []
        for lv in study.levels:
            for kind, f in lv.f_Hz.items():
                err = study.error(lv, kind) if kind in study.reference_Hz else ""
                ex = study.error(lv, kind, "exact") if kind in study.exact_Hz else ""
                rows.append((lv.element_order, lv.mesh_size * 1e3, lv.ndof, lv.wall_s["total"], kind, f, err, ex))
        write_csv(args.out / "convergence.csv", ["order", "size_mm", "ndof", "wall_s", "kind", "f_Hz",
                                                "error_rel_richardson", "error_rel_exact"], rows)
        save_figure(convergence_figure(study, f"D = {spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm"),
                    args.out / "convergence.png")
        write_json(args.out / "provenance.json", provenance("convergence", magnet_inputs(args), result=result))
    if not args.json:
        print(f"{'order':>5} {'h_mm':>7} {'ndof':>8} {'wall_s':>7}  " + "  ".join(f"{k:>22}" for k in study.reference_Hz))
        for lv in study.levels:
            cells = [f"{lv.f_Hz[k]:12.3f} ({study.error(lv, k):.1e})" if k in lv.f_Hz else " " * 22
                     for k in study.reference_Hz]
            print(f"{lv.element_order:>5} {lv.mesh_size * 1e3:7.3f} {lv.ndof:8d} {lv.wall_s['total']:7.2f}  "
                  + "  ".join(cells))
        print("reference (Richardson, P2): " + ", ".join(f"{k} {v:.3f} Hz (rate {study.rate[k]:.2f})"
                                                        for k, v in study.reference_Hz.items()))
        if study.exact_Hz:
            print(f"exact torsional: {study.exact_Hz['torsional']:.3f} Hz")
    return result


#: The modal expansion of C(f) keeps the modes up to this multiple of the highest frequency asked for.
CUTOFF_FACTOR = 2.5


def check_cutoff(spec, f_max: float, what: str) -> None:
    """Refuse (before any work) an f_max whose modal cut-off CUTOFF_FACTOR x f_max needs too many modes."""
    if f_max > 0:
        modal_guard(spec, CUTOFF_FACTOR * f_max, f"{what} (modes to {CUTOFF_FACTOR:g} x {f_max:g} Hz)",
                    lambda f: f"the frequencies must stay below {f / CUTOFF_FACTOR:.3g} Hz")


def compliance_of(args, spec, f_max: float):
    """Model, exact modes up to 2.5 f_max and the interface compliance of the options' definition."""
    check_cutoff(spec, f_max, "the highest frequency")
    definition = getattr(args, "definition", "face")
    a_p = getattr(args, "patch_radius_mm", None)
    if definition == "patch":
        # the patch load must be resolved: its circle imprinted in the mesh, elements of a_p / 8
        # within 1.25 a_p growing at slope 0.3 (the settings of tests/test_compliance.py)
        spec = replace(spec, refine_radius=1.25e-3 * a_p, refine_size=a_p * 1e-3 / 8, refine_growth=0.3,
                       patch_radius=a_p * 1e-3)
    model, timings = build_magnet(spec)
    t = time.perf_counter()
    modes = (solve_modes_up_to(model, CUTOFF_FACTOR * f_max, classify=False, backend=args.backend)
             if f_max > 0 else None)
    ic = interface_compliance(model, modes, definition=definition,
                              patch_radius=None if a_p is None else a_p * 1e-3, backend=args.backend)
    timings["solve"] = time.perf_counter() - t
    return model, modes, ic, timings


def cmd_compliance_mesh(args) -> dict:
    """``femgran compliance --mesh FILE --interface GROUP --fix ...``: the face compliance of a user's body."""
    if args.interface is None:
        raise ValueError("--mesh needs --interface GROUP (the face whose compliance is wanted)")
    if args.definition != "face":
        raise ValueError("with --mesh only --definition face is available")
    if not args.fix:
        raise ValueError("a static compliance needs a supported body: give --fix GROUP:xyz")
    freqs = _compliance_frequencies(args)
    if any(not (f >= 0) for f in freqs):
        raise ValueError("--f-Hz values must be >= 0")
    model, timings, supports = mesh_model(args)
    if args.interface not in model.mesh.facets:
        raise ValueError(f"--interface: the mesh has no surface group {args.interface!r}; "
                         f"it has {sorted(model.mesh.facets)}")
    f_max = max(freqs, default=0.0)
    if f_max > 0:  # the body's volume and stiffest-wave material bound the modes below the cut-off
        x = model.mesh.points[model.mesh.tets[:, :4]]
        volume = float(np.abs(np.linalg.det(x[:, 1:] - x[:, :1])).sum() / 6)
        body_modal_guard(volume, next(iter(model.materials.values())), f"{args.mesh} ({volume * 1e6:.3g} cm^3)",
                         CUTOFF_FACTOR * f_max, f"--f-Hz {f_max:g} (modes to {CUTOFF_FACTOR:g} x {f_max:g} Hz)",
                         lambda f: f"the frequencies must stay below {f / CUTOFF_FACTOR:.3g} Hz")
    t = time.perf_counter()
    modes = (solve_modes_up_to(model, CUTOFF_FACTOR * f_max, classify=False, backend=args.backend)
             if f_max > 0 else None)
    ic = interface_compliance(model, modes, group=args.interface, backend=args.backend)
    timings["solve"] = time.perf_counter() - t
    result = json_output.compliance_mesh(ic, model, args.interface, _mesh_summary(model, args, supports), timings,
                                         freqs)
    if args.out:
        write_json(args.out / "compliance.json", result)
        write_json(args.out / "provenance.json", provenance("compliance", {"mesh": str(args.mesh),
                                                                          "fix": args.fix}, timings))
    if not args.json:
        print(f"face compliance of {args.interface!r} on {args.mesh}: lateral {result['lateral_m_per_N']:.4e} m/N, "
              f"axial {result['axial_m_per_N']:.4e} m/N, twist {result['twist_rad_per_Nm']:.4e} rad/(N m)")
    return result


def cmd_compliance(args) -> dict:
    if args.mesh is not None:
        return cmd_compliance_mesh(args)
    _mesh_only(args, "fix", "material", "interface")
    spec = magnet_from_args(args)
    freqs = _compliance_frequencies(args)
    if any(not (f >= 0) for f in freqs):
        raise ValueError("--f-Hz values must be >= 0")
    check_cutoff(spec, max(freqs, default=0.0), f"--f-Hz {max(freqs, default=0.0):g}")
    if args.definition == "patch" and args.patch_radius_mm is None:
        raise ValueError("--definition patch needs --patch-radius-mm")
    # below D/1000 gmsh cannot imprint the circle on the face, and it is far below any Hertz contact radius
    require(args, "patch_radius_mm", lambda v: 1e-3 * args.diameter_mm <= v < 0.5 * args.diameter_mm,
            f"in [D/1000 = {1e-3 * args.diameter_mm:g} mm, D/2 = {0.5 * args.diameter_mm:g} mm) (inside the top "
            "face, and meshable)")
    model, modes, ic, timings = compliance_of(args, spec, max(freqs, default=0.0))
    result = json_output.compliance_magnet(ic, model, args.definition, timings, freqs, args.patch_radius_mm)
    if args.out:
        write_json(args.out / "compliance.json", result)
        write_json(args.out / "provenance.json", provenance("compliance", magnet_inputs(args), timings))
    if not args.json:
        print(f"{args.definition} compliance of D = {spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm:")
        print(f"  lateral {result['lateral_m_per_N']:.4e} m/N, axial {result['axial_m_per_N']:.4e} m/N, "
              f"twist {result['twist_rad_per_Nm']:.4e} rad/(N m); off-diagonal {result['offdiagonal_rel']:.1e}")
        for d in result.get("dynamic", []):
            print(f"  {d['f_Hz']:10.1f} Hz: lateral {d['lateral_m_per_N']:.4e}, axial {d['axial_m_per_N']:.4e}, "
                  f"twist {d['twist_rad_per_Nm']:.4e}")
    return result
