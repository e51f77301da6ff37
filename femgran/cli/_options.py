"""Options shared by the commands, and their translation into the library's own specs.

Every option carries its unit; :func:`setup_from_args` and :func:`magnet_from_args`
turn them into a :class:`~femgran.lattice.ChainSetup` and a
:class:`~femgran.fem.magnet.MagnetSpec` (which validate the values).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from .. import paper
from ..limits import (ASPECT_RANGE, MAGNET_SIZE_RANGE_MM, check_budget, BEAD_DIAMETER_RANGE_MM, HERTZ_RADIUS_MAX, MAX_FREQUENCIES, MAX_FREQUENCY_HZ,
                      MAX_MAGNET_MODES,
                      P_RANGE, P_REASON, SUBSTRATE_RATIO_MAX, modes_below)
from typing import TYPE_CHECKING

# numpy and femgran.fem.geometry (numpy, hashlib) are imported where used: the top-level parser
# (`femgran --version`) comes from this module and needs neither (issue 22)
if TYPE_CHECKING:  # the FEM modules import scikit-fem: only the magnet commands load them (lazily, below)
    import numpy as np

    from ..fem.magnet import MagnetSpec
from ..lattice import SHEAR_MODELS, ChainSetup, ContactStiffness, paper_setup, substrate_contact
from ..lattice.contact import contact_radius, effective_modulus
from ..materials import NDFEB, STEEL_440C, Material

__all__ = ["UsageError", "Parser", "add_common", "add_chain_options", "add_magnet_options", "add_top_options",
           "top_from_args", "setup_from_args",
           "magnet_from_args", "contact_from_args", "materials_from_args", "chain_inputs", "magnet_inputs", "assumption_note",
           "frequencies", "planes_of", "check_chain_options", "modal_guard", "body_modal_guard"]


class UsageError(Exception):
    """Bad command-line syntax (argparse's complaint), exit code 2."""


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error message and exit code 2."""

    def error(self, message):  # noqa: D401 - argparse API
        raise UsageError(f"{self.prog}: {message}")


def output_folder(text: str) -> Path:
    """argparse type of --out: a non-empty path."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder, got ''")
    return Path(text)


def add_common(p: argparse.ArgumentParser) -> None:
    """--json, --out, --debug and --force, which every command takes."""
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout, nothing else")
    p.add_argument("--out", metavar="DIR", type=output_folder, help="write tables, figures and provenance.json in this folder (none by default)")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.add_argument("--force", action="store_true",
                   help="run even when the size guard estimates more memory or time than this machine has, "
                        "and write into an --out folder that holds files femgran did not write (kept; same "
                        "names replaced)")


# ----------------------------------------------------------------------------- checks in the user's units


def option(dest: str) -> str:
    """The option of an argparse destination: ``height_mm`` -> ``--height-mm``."""
    return "--" + dest.replace("_", "-")


def require(args, dest: str, ok, what: str) -> None:
    """A ValueError naming the option unless ``ok(value)`` (skipped when the option is absent or None)."""
    v = getattr(args, dest, None)
    if v is not None and not ok(v):
        raise ValueError(f"{option(dest)} must be {what}, got {v:g}" if isinstance(v, (int, float))
                         else f"{option(dest)} must be {what}, got {v!r}")


def positive(args, *dests: str) -> None:
    """Each option given must be > 0."""
    for d in dests:
        require(args, d, lambda v: v > 0, "> 0")


def size_guard(args, what: str, *, nbytes: float = 0.0, seconds: float = 0.0, dofs: float = 0.0) -> None:
    """Refuse (ValueError) work estimated beyond the machine's budget, unless --force (:func:`femgran.limits.check_budget`)."""
    check_budget(what, nbytes=nbytes, seconds=seconds, dofs=dofs, force=getattr(args, "force", False))


def add_chain_options(p: argparse.ArgumentParser, *, value_model: bool = False) -> None:
    """The chain's options; ``value_model``: the shear model may also be ``value`` (--Kt-S-N-per-m)."""
    g = p.add_argument_group("chain (defaults: the paper's setup)")
    g.add_argument("--F0-N", type=float, default=paper.F0_N, help="bead-bead static force [N] (%(default)s)")
    g.add_argument("--F-N", type=float, default=paper.F_N, help="bead-magnet static force [N] (%(default)s)")
    g.add_argument("--bead-diameter-mm", type=float, default=paper.BEAD_DIAMETER_M * 1e3,
                   help="bead diameter [mm] (%(default)s)")
    g.add_argument("--bead-E-GPa", type=float, default=STEEL_440C.E / 1e9,
                   help="bead Young's modulus [GPa] (%(default)s: steel 440C)")
    g.add_argument("--bead-nu", type=float, default=STEEL_440C.nu, help="bead Poisson's ratio (%(default)s)")
    g.add_argument("--bead-rho-kg-m3", type=float, default=STEEL_440C.rho, help="bead density [kg/m^3] (%(default)s)")
    g.add_argument("--magnet-E-GPa", type=float, default=NDFEB.E / 1e9,
                   help="the magnet's Young's modulus [GPa], its contact and its FEM body (%(default)s: NdFeB)")
    g.add_argument("--magnet-nu", type=float, default=NDFEB.nu, help="the magnet's Poisson's ratio (%(default)s)")
    g.add_argument("--magnet-rho-kg-m3", type=float, default=NDFEB.rho, help="magnet density [kg/m^3] (%(default)s)")
    g.add_argument("--p", type=float, default=paper.P_MASS_RATIO, help="mass distribution p = m R^2 / I (%(default)s)")
    g.add_argument("--shear-model", choices=SHEAR_MODELS if value_model else SHEAR_MODELS[:2],
                   default="hertz", help="bead-magnet shear stiffness: Mindlin, or rough contact F/lambda"
                   + (", or the value of --Kt-S-N-per-m" if value_model else "") + " (%(default)s)")
    g.add_argument("--lambda-um", type=float, default=paper.LAMBDA_M * 1e6,
                   help="elastic length lambda of the rough model [um] (%(default)s)")
    g.add_argument("--Kt-S-N-per-m", type=float, default=None,
                   help="bead-magnet shear stiffness [N/m] given directly")
    g.add_argument("--eta2", type=float, default=None, help="bead-magnet shear stiffness as eta2 = Kt_S / K_S")


def materials_from_args(args) -> tuple[Material, Material]:
    """The bead's and the magnet's :class:`~femgran.materials.Material` of the chain options."""
    bead = Material(E=args.bead_E_GPa * 1e9, nu=args.bead_nu, rho=args.bead_rho_kg_m3, name="bead")
    magnet = Material(E=args.magnet_E_GPa * 1e9, nu=args.magnet_nu, rho=args.magnet_rho_kg_m3, name="magnet")
    return bead, magnet


def check_chain_options(args) -> None:
    """The chain options' physical ranges, in the user's units (before any stiffness is computed)."""
    positive(args, "F0_N", "F_N", "bead_E_GPa", "bead_rho_kg_m3", "magnet_E_GPa", "magnet_rho_kg_m3", "lambda_um")
    lo, hi = BEAD_DIAMETER_RANGE_MM
    require(args, "bead_diameter_mm", lambda v: lo <= v <= hi, f"in [{lo:g}, {hi:g}] mm (1 um to 1 m)")
    lo, hi = P_RANGE
    require(args, "p", lambda v: lo <= v <= hi, f"in [{lo:g}, {hi:g}] {P_REASON}")
    require(args, "eta2", lambda v: 0 <= v <= SUBSTRATE_RATIO_MAX,
            f"in [0, {SUBSTRATE_RATIO_MAX:g}] (K̃_S / K_S: beyond, the substrate holds the bead rigidly in shear)")
    require(args, "Kt_S_N_per_m", lambda v: v >= 0, ">= 0")
    bead, magnet = materials_from_args(args)
    R = 0.5 * args.bead_diameter_mm * 1e-3
    for dest, R_eff, E_star, what in (("F0_N", R / 2, effective_modulus(bead, bead), "bead-bead"),
                                      ("F_N", R, effective_modulus(bead, magnet), "bead-magnet")):
        a = contact_radius(getattr(args, dest), R_eff, E_star)
        if a > HERTZ_RADIUS_MAX * R:
            raise ValueError(f"{option(dest)} {getattr(args, dest):g}: the {what} Hertz contact radius "
                             f"{a * 1e3:.3g} mm is more than {HERTZ_RADIUS_MAX:g} x the bead radius "
                             f"{R * 1e3:.3g} mm (Hertz theory needs a << R): a smaller force or a larger bead")


def _check_substrate_ratios(args, setup: ChainSetup) -> None:
    """The bead-magnet stiffnesses at most SUBSTRATE_RATIO_MAX x the bead-bead K_S, naming what set them."""
    for name, eta, what in (("eta2", setup.eta2, "shear K̃_S"), ("eta3", setup.eta3, "normal K̃_N"),
                            ("eta5", setup.eta5, "torsional K̃_T / R^2")):
        if eta <= SUBSTRATE_RATIO_MAX:
            continue
        if name == "eta2" and getattr(args, "Kt_S_N_per_m", None) is not None:
            cause = f"--Kt-S-N-per-m {args.Kt_S_N_per_m:g}"
        elif name == "eta2" and args.shear_model == "rough":
            cause = f"--lambda-um {args.lambda_um:g} (K̃_S = F / lambda)"
        else:
            cause = f"--F-N {args.F_N:g} with --F0-N {args.F0_N:g}"
        raise ValueError(f"{cause}: the bead-magnet {what} is {eta:.3g} x the bead-bead K_S "
                         f"({setup.K_S:.3g} N/m), more than {SUBSTRATE_RATIO_MAX:g} x (beyond, the substrate "
                         "holds the bead rigidly and the cell's matrices leave floating point)")


def setup_from_args(args) -> ChainSetup:
    """The :class:`~femgran.lattice.ChainSetup` described by the chain options.

    For the ``value`` shear model the chain carries the Mindlin K̃_S unless
    --Kt-S-N-per-m is given (the contact itself comes from :func:`contact_from_args`).
    The options are checked in their units first (:func:`check_chain_options`), and the
    bead-magnet stiffnesses against the bead-bead ones.
    """
    if args.Kt_S_N_per_m is not None and args.eta2 is not None:
        raise ValueError("give either --Kt-S-N-per-m or --eta2, not both")
    check_chain_options(args)
    bead, magnet = materials_from_args(args)
    setup = paper_setup(
        F0=args.F0_N, F=args.F_N, bead_diameter=args.bead_diameter_mm * 1e-3, bead=bead, magnet=magnet,
        p=args.p, shear_model="hertz" if args.shear_model == "value" else args.shear_model,
        elastic_length=args.lambda_um * 1e-6, Kt_S=args.Kt_S_N_per_m,
    )
    if args.eta2 is not None:
        setup = setup.with_eta2(args.eta2)
    _check_substrate_ratios(args, setup)
    return setup


def contact_from_args(args, setup: ChainSetup) -> ContactStiffness:
    """The bead–magnet contact of the options' shear model at --F-N."""
    bead, magnet = materials_from_args(args)
    return substrate_contact(args.shear_model, args.F_N, setup.radius, bead, magnet,
                             elastic_length=args.lambda_um * 1e-6, value=args.Kt_S_N_per_m)


def chain_inputs(args) -> dict:
    """The chain options as given (for provenance)."""
    keys = ("F0_N", "F_N", "bead_diameter_mm", "bead_E_GPa", "bead_nu", "bead_rho_kg_m3", "magnet_E_GPa",
            "magnet_nu", "magnet_rho_kg_m3", "p", "shear_model", "lambda_um", "Kt_S_N_per_m", "eta2")
    return {k: getattr(args, k) for k in keys if hasattr(args, k)}


def add_magnet_options(p: argparse.ArgumentParser, geometry: bool = True) -> None:
    """The FEM magnet's options (``geometry``: with --diameter-mm and --height-mm)."""
    from ..fem.geometry import DEFAULT_DIAMETER_M, TALL_HEIGHT_M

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
    # a command with the chain's options too has --magnet-E-GPa etc. for the same magnet (one_magnet):
    # those are documented, these are their aliases (both kept: users' scripts use either)
    alias = "--magnet-E-GPa" in p._option_string_actions
    g.add_argument("--E-GPa", type=float, default=NDFEB.E / 1e9,
                   help="alias of --magnet-E-GPa (one magnet; %(default)s)" if alias
                   else "the magnet's Young's modulus [GPa] (%(default)s: NdFeB)")
    g.add_argument("--nu", type=float, default=NDFEB.nu,
                   help="alias of --magnet-nu (%(default)s)" if alias else "the magnet's Poisson's ratio (%(default)s)")
    g.add_argument("--rho-kg-m3", type=float, default=NDFEB.rho,
                   help="alias of --magnet-rho-kg-m3 (%(default)s)" if alias
                   else "the magnet's density [kg/m^3] (%(default)s)")
    g.add_argument("--support", choices=("clamped", "glue"), default="clamped",
                   help="clamped base, or a glue layer clamped at its bottom (%(default)s)")
    g.add_argument("--glue-thickness-um", type=float, default=100.0, help="glue thickness [um] (%(default)s)")
    g.add_argument("--glue-E-GPa", type=float, default=3.0, help="glue Young's modulus [GPa] (%(default)s)")
    g.add_argument("--glue-nu", type=float, default=0.35, help="glue Poisson's ratio (%(default)s)")
    g.add_argument("--glue-rho-kg-m3", type=float, default=1200.0, help="glue density [kg/m^3] (%(default)s)")
    g.add_argument("--backend", default="auto", choices=("auto", "pardiso", "cholmod", "superlu"),
                   help="sparse factorisation (%(default)s)")


def add_top_options(p: argparse.ArgumentParser) -> None:
    """--top and the bead's options (the bead on the magnet's top face, femgran.fem.attachments)."""
    from ..fem.geometry import TOPS

    g = p.add_argument_group("top face (default: free)")
    g.add_argument("--top", choices=TOPS, default="free",
                   help="free top face; the bead bonded as a rigid body (bead-bonded); the bead as a "
                        "point mass on the face-averaged motion (bead-mass) (%(default)s)")
    g.add_argument("--bond-radius-mm", type=float, default=None,
                   help="radius [mm] of the bonded disc around the contact point (default: the whole face)")
    g.add_argument("--bead-diameter-mm", type=float, default=paper.BEAD_DIAMETER_M * 1e3,
                   help="bead diameter [mm] (%(default)s; steel 440C)")


def top_from_args(args, D: float) -> dict:
    """The MagnetSpec fields of the top options, checked in the user's units (D in m)."""
    top = getattr(args, "top", "free")
    r = getattr(args, "bond_radius_mm", None)
    positive(args, "bead_diameter_mm")
    if r is not None:
        if top == "free":
            raise ValueError("--bond-radius-mm needs --top bead-bonded or bead-mass")
        require(args, "bond_radius_mm", lambda v: 0 < v <= 0.5 * D * 1e3 * (1 + 1e-9),
                f"in (0, D/2 = {0.5 * D * 1e3:g} mm] (inside the top face)")
    if top == "free":
        return {}
    return {"top": top, "bond_radius": None if r is None else r * 1e-3,
            "bead_diameter": args.bead_diameter_mm * 1e-3}


def check_geometry(args, D: float, H: float, *, d_opt: str = "--diameter-mm", h_opt: str = "--height-mm") -> None:
    """A magnet D x H [m] the meshes are made for: H/D in ASPECT_RANGE, --mesh-size-mm smaller than the body."""
    lo, hi = ASPECT_RANGE
    if not lo <= H / D <= hi:
        raise ValueError(f"{h_opt} {H * 1e3:g} is {H / D:.3g} x {d_opt} {D * 1e3:g}: "
                         f"magnets are meshed for H/D in [{lo:g}, {hi:g}]")
    h = getattr(args, "mesh_size_mm", None)
    if h is not None and h * 1e-3 >= min(D, H):
        raise ValueError(f"--mesh-size-mm {h:g} is larger than the body (D {D * 1e3:g} mm, "
                         f"H {H * 1e3:g} mm): it must be smaller than both")


def estimated_dofs(spec: MagnetSpec) -> float:
    """The magnet mesh's DOF count estimated from its volume and element size (before meshing)."""
    return spec.estimated_dofs()


def dof_guard(args, spec: MagnetSpec) -> None:
    """Refuse (unless --force) a magnet mesh estimated beyond :data:`femgran.limits.MAX_DOF`."""
    D, H = spec.diameter, spec.height
    size_guard(args, f"the mesh of the magnet D = {D * 1e3:g} mm, H = {H * 1e3:g} mm", dofs=estimated_dofs(spec))


def magnet_from_args(args, height=None, diameter=None, guard: bool = True) -> MagnetSpec:
    """The :class:`~femgran.fem.magnet.MagnetSpec` described by the magnet options.

    Every option is checked in its own unit first (the spec's own checks are in SI),
    with the size guard on the estimated number of DOF. ``height``/``diameter`` [m]
    are placeholders for a command that sets the geometry itself (calibrate, table):
    it checks each geometry with :func:`check_geometry` and :func:`dof_guard`. ``guard=False`` leaves
    the 3D mesh's size guard to a caller that builds no 3D mesh (``modes --method axisymmetric``).
    """
    from ..fem.magnet import MagnetSpec
    from ..fem.solvers import check_backend

    check_backend(getattr(args, "backend", "auto") or "auto")
    positive(args, "diameter_mm", "height_mm", "mesh_size_mm", "glue_thickness_um", "E_GPa", "rho_kg_m3",
             "glue_E_GPa", "glue_rho_kg_m3")
    require(args, "nu", lambda v: -1 < v < 0.5, "in (-1, 0.5)")
    require(args, "glue_nu", lambda v: -1 < v < 0.5, "in (-1, 0.5)")
    mat = Material(E=args.E_GPa * 1e9, nu=args.nu, rho=args.rho_kg_m3, name="magnet")
    glue = Material(E=args.glue_E_GPa * 1e9, nu=args.glue_nu, rho=args.glue_rho_kg_m3, name="glue")
    H = height if height is not None else args.height_mm * 1e-3
    D = diameter if diameter is not None else args.diameter_mm * 1e-3
    own = height is None and diameter is None
    if own:
        check_geometry(args, D, H)
    lo, hi = MAGNET_SIZE_RANGE_MM
    for dest in ("diameter_mm", "height_mm"):
        require(args, dest, lambda v: lo <= v <= hi, f"in [{lo:g}, {hi:g}] mm (10 um to 1 m)")
    h = None if args.mesh_size_mm is None else args.mesh_size_mm * 1e-3
    spec = MagnetSpec(diameter=D, height=H, material=mat, support=args.support,
                      glue_thickness=args.glue_thickness_um * 1e-6, glue=glue, mesh_size=h,
                      element_order=args.order, resolution=args.resolution, **top_from_args(args, D))
    if own and guard:
        dof_guard(args, spec)
    return spec


def modal_guard(spec: MagnetSpec, cutoff_Hz: float, what: str, limit) -> None:
    """Refuse a modal cut-off that would need more modes than a modal expansion computes.

    ``what`` names the option that set the cut-off; ``limit(f_Hz)`` turns the highest
    allowed cut-off [Hz] into the bound on that option (a sentence in its unit).
    The count is Weyl's estimate for the magnet's volume and material (a lower estimate).
    """
    V = math.pi * spec.diameter**2 / 4 * spec.height
    body = f"the magnet D = {spec.diameter * 1e3:g} mm, H = {spec.height * 1e3:g} mm"
    body_modal_guard(V, spec.material, body, cutoff_Hz, what, limit)


def body_modal_guard(volume: float, material: Material, body: str, cutoff_Hz: float, what: str, limit) -> None:
    """:func:`modal_guard` for any body of ``volume`` [m^3] and ``material``, named ``body`` in the message."""
    m = material
    n = modes_below(cutoff_Hz, volume, m.E, m.nu, m.rho)
    if n > MAX_MAGNET_MODES:
        f_lim = cutoff_Hz * (MAX_MAGNET_MODES / n) ** (1 / 3)
        raise ValueError(f"{what}: the modal cut-off {cutoff_Hz:.3g} Hz leaves about {n:.2g} modes of {body}, "
                         f"more than the {MAX_MAGNET_MODES} a modal expansion computes: {limit(f_lim)}")


def one_magnet(args) -> None:
    """Commands with both the chain's magnet options (the contact) and the FEM magnet's: one modulus each.

    --magnet-E-GPa/--magnet-nu set the contact's flat; --E-GPa/--nu the FEM magnet. They
    describe one magnet: a value given to one only is used for both; two different values
    are an error.
    """
    for contact, fem in (("magnet_E_GPa", "E_GPa"), ("magnet_nu", "nu"), ("magnet_rho_kg_m3", "rho_kg_m3")):
        a, b = getattr(args, contact), getattr(args, fem)
        if a == b:
            continue
        default = {"magnet_E_GPa": NDFEB.E / 1e9, "magnet_nu": NDFEB.nu, "magnet_rho_kg_m3": NDFEB.rho}[contact]
        if a != default and b != default:
            raise ValueError(f"{option(contact)} {a:g} and {option(fem)} {b:g} describe the same magnet: give one")
        setattr(args, contact, b if a == default else a)
        setattr(args, fem, b if a == default else a)


def magnet_inputs(args) -> dict:
    """The magnet options as given (for provenance)."""
    keys = ("diameter_mm", "height_mm", "order", "mesh_size_mm", "resolution", "E_GPa", "nu", "rho_kg_m3",
            "support", "glue_thickness_um", "glue_E_GPa", "glue_nu", "glue_rho_kg_m3", "backend",
            "top", "bond_radius_mm", "bead_diameter_mm")
    return {k: getattr(args, k) for k in keys if hasattr(args, k)}


def assumption_note(spec: MagnetSpec) -> str | None:
    """The sentence every magnet output carries when D is the assumed 10 mm."""
    from ..fem.geometry import DEFAULT_DIAMETER_M

    if abs(spec.diameter - DEFAULT_DIAMETER_M) < 1e-12:
        return "magnet diameter D = 10 mm is an assumption: the paper does not give it"
    return None


def frequencies(args, default) -> np.ndarray:
    """--f-range-Hz LO HI N, else --f-Hz, else ``default`` [Hz]; at most MAX_FREQUENCIES of them."""
    import numpy as np

    if getattr(args, "f_range_Hz", None):
        lo, hi, n = args.f_range_Hz
        if not (0 < lo < hi) or n < 1 or n != int(n):
            raise ValueError(f"--f-range-Hz needs 0 < LO < HI and a whole N >= 1, got {lo:g} {hi:g} {n:g}")
        if n > MAX_FREQUENCIES:
            raise ValueError(f"--f-range-Hz: N must be <= {MAX_FREQUENCIES:d} frequencies, got {n:g}")
        if hi > MAX_FREQUENCY_HZ:
            raise ValueError(f"--f-range-Hz: HI must be <= {MAX_FREQUENCY_HZ:g} Hz (quasi-static contacts: the "
                             f"shear wavelength in steel is 3 um there), got {hi:g}")
        return np.linspace(lo, hi, int(n))
    if getattr(args, "f_Hz", None):
        if len(args.f_Hz) > MAX_FREQUENCIES:
            raise ValueError(f"--f-Hz: at most {MAX_FREQUENCIES:d} frequencies, got {len(args.f_Hz)}")
        if max(args.f_Hz) > MAX_FREQUENCY_HZ:
            raise ValueError(f"--f-Hz values must be <= {MAX_FREQUENCY_HZ:g} Hz (quasi-static contacts: the "
                             f"shear wavelength in steel is 3 um there), got {max(args.f_Hz):g}")
        return np.asarray(args.f_Hz, dtype=float)
    return np.asarray(default, dtype=float)


def planes_of(args) -> list:
    """--plane as a list of plane names."""
    return ["sagittal", "horizontal"] if args.plane == "both" else [args.plane]
