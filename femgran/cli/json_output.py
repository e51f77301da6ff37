"""The ``--json`` contract of every ``femgran`` command, in one place: a schema per command and the builders.

Each command prints one JSON object on stdout with ``--json``. Its keys and their value shapes are
a contract users' scripts rely on (DESIGN §9): a key is never renamed or dropped, keys may be
added. This module is that contract's one home:

* :data:`SCHEMAS` holds, per command, every key with its JSON type, its unit and a one-line
  meaning (and, for a key that is not always there, when it is); nested objects list their own
  keys the same way. :func:`describe` prints a command's schema as text.
* The builders (:func:`stiffness`, :func:`dispersion`, ..., :func:`array_force_table`) make each
  command's object from the typed results the library returns (frozen dataclasses); the command
  functions in ``femgran/cli/*.py`` return what these build and nothing else.
* :func:`check_keys` checks an object's keys against its command's schema (every key it has is
  listed, every key always present is there, at every depth); :func:`check` adds the JSON
  types. ``tests/test_cli_golden.py`` runs both on every command's golden output and checks
  that each schema lists exactly the keys the commands emit.

``run`` and ``run --dry-run`` are built here too (:func:`run`, :func:`dry_run`, from a
``StudyResult`` and a ``Plan``); ``femgran run`` checks what it prints against :data:`SCHEMAS`
(:func:`check_keys`) and hands the same objects to the report for ``provenance.json``.

Imports nothing heavy (stdlib and :mod:`femgran.paper`): ``stiffness --json`` must stay light.
Units: SI unless the key's name says otherwise (``_mm``, ``_um``, ``_Hz``); ``1`` marks a
dimensionless number, ``count`` an integer count, an empty unit a string, flag or label.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import paper

__all__ = ["Key", "SCHEMAS", "ContractError", "keys", "check_keys", "check", "schema_paths", "emitted_paths",
           "describe", "velocity_unit",
           "stiffness", "dispersion", "fit_shear", "modes_magnet", "modes_mesh", "calibrate", "convergence",
           "compliance_magnet", "compliance_mesh", "substrate", "table", "coupled", "fem_substrate",
           "complex_bands", "chain", "force", "force_table", "array_force", "array_force_table"]


@dataclass(frozen=True)
class Key:
    """One key of a command's JSON object.

    Attributes
    ----------
    name : str
    type : str
        Its JSON type: ``number``, ``integer``, ``string``, ``boolean``, ``null``, ``any``,
        ``object``, ``array<T>``, ``map<T>`` (an object whose keys are named in the meaning, each
        value a T), alternatives joined by ``|`` (``number|null``).
    unit : str
        ``1`` dimensionless, ``count`` an integer count, ``""`` not a quantity.
    meaning : str
        One line.
    when : str or None
        None: always present; else when it is.
    keys : tuple of Key
        The keys of the innermost object of ``type`` (an ``object``, each entry of an
        ``array<object>``, each value of a ``map<object>``).
    """

    name: str
    type: str
    unit: str
    meaning: str
    when: str | None = None
    keys: tuple = ()


class ContractError(Exception):
    """A command's JSON object does not match its schema (a bug: the schema or the builder is wrong)."""


def K(name, type, unit, meaning, when=None, keys=()):  # noqa: A002 - the schema's own word
    return Key(name, type, unit, meaning, when, tuple(keys))


# ---- the shared parts ----------------------------------------------------------------------------------------

_TIMINGS = K("timings_s", "map<number>", "s", "wall time per step (mesh, assemble, solve, ..., total); run-dependent")
_NOTE = K("note", "string", "", "an assumption the result rests on (the magnet diameter the paper does not give)",
          when="an assumption applies")
_NDOF = K("ndof", "integer", "count", "unknowns of the finite-element model (the finest solve's)")
_GAPS = K("gaps_Hz", "array<array<number>>", "Hz", "band gaps as [lower, upper] edges")
_COMPLIANCE_DIAGONAL = (
    K("lateral_m_per_N", "number", "m/N", "lateral compliance u_x / F_x of the interface"),
    K("axial_m_per_N", "number", "m/N", "axial compliance u_y / F_y of the interface"),
    K("twist_rad_per_Nm", "number", "rad/(N m)", "twist compliance theta_y / M_y of the interface"),
)
_MESH_SUMMARY = (
    K("nodes", "integer", "count", "mesh nodes (with --method axisymmetric: the section grid's vertices)"),
    K("elements", "integer", "count", "tetrahedra (with --method axisymmetric: the section's quads)"),
    K("order", "integer", "1", "geometric order of the elements (1 straight, 2 curved)"),
)
_USER_MESH = (
    K("file", "string", "", "the --mesh file as given", when="--mesh"),
    K("units", "string", "", "--mesh-units: the unit of the file's coordinates", when="--mesh"),
    K("volume_groups", "array<string>", "", "the mesh's volume physical groups", when="--mesh"),
    K("surface_groups", "array<string>", "", "the mesh's surface physical groups", when="--mesh"),
    K("supports", "map<string>", "", "group -> the components held at zero (--fix)", when="--mesh"),
)
_FEM_SUBSTRATE = (
    K("magnet_ndof", "integer", "count", "unknowns of the magnet's finite-element model", when="--substrate fem"),
    K("magnet_modes", "integer", "count", "magnet modes in the modal expansion of C(f)", when="--substrate fem"),
    K("valid_below_Hz", "number", "Hz", "C(f) is valid below this frequency (the modal cut-off)",
      when="--substrate fem"),
)
_DISPERSION_PLANE = (
    K("k_pi_over_a", "array<number>", "pi/a", "the wavenumbers, over [0, 1]"),
    K("f_Hz", "array<array<number>>", "Hz", "per band, the frequency at each wavenumber"),
    _GAPS,
    K("zgv", "array<object>", "", "zero-group-velocity points", keys=(
        K("band", "integer", "1", "the band: 0-based within its plane, sorted by frequency"),
        K("k_pi_over_a", "number", "pi/a", "its wavenumber"),
        K("f_Hz", "number", "Hz", "its frequency"),
    )),
)
_DISPERSION = (
    K("f0_Hz", "number", "Hz", "omega_0 / 2 pi = sqrt(K_S / m) / 2 pi, the reference frequency"),
    K("planes", "map<object>", "", "per plane (sagittal, horizontal) its bands", keys=_DISPERSION_PLANE),
)
_MODE = (
    K("f_Hz", "number", "Hz", "the mode's frequency"),
    K("kind", "string", "", "its label: rigid, flexural, torsional, axial, ... or in-plane/out-of-plane"),
    K("polarisation", "string|null", "", "its polarisation (x, z, ...) where the classification gives one"),
    K("residual", "number", "1", "its relative backward error (a round-off diagnostic)"),
    K("rotation_residual", "number|null", "1",
      "the backward error of the rotated vector of a degenerate pair (null where nothing was rotated)"),
    K("harmonic", "integer", "1", "its circumferential harmonic n (n >= 1: one of a pair, the x or z one)",
      when="--method axisymmetric"),
)
_MODES_COMMON = (
    K("modes", "array<object>", "", "the modes, lowest first", keys=_MODE),
    _NDOF,
    _TIMINGS,
    K("backend", "string", "", "the sparse solver used; machine-dependent"),
    K("orthogonality_error", "number", "1", "max |Phi^T M Phi - I| (a round-off diagnostic)"),
    K("f_flex1_Hz", "number", "Hz", "the first flexural frequency", when="a flexural mode was found"),
)
_DYNAMIC = (
    K("dynamic", "array<object>", "", "C(f) at each --f-Hz", when="--f-Hz",
      keys=(K("f_Hz", "number", "Hz", "the frequency"), *_COMPLIANCE_DIAGONAL)),
    K("dynamic_valid_below_Hz", "number", "Hz", "C(f) is valid below this frequency (the modal cut-off)",
      when="--f-Hz"),
    K("n_modes", "integer", "count", "modes in the modal expansion of C(f)", when="--f-Hz"),
)
_COMPLIANCE_MATRIX = (
    K("matrix", "array<array<number>>", "SI", "the 4 x 4 static compliance of interface_dofs [m/N, m/(N m), rad/N, "
      "rad/(N m)]"),
    K("offdiagonal_rel", "number", "1", "the largest off-diagonal coupling relative to the diagonal"),
    K("interface_dofs", "array<string>", "", "the interface's degrees of freedom: u_x, u_y, u_z, theta_y"),
    _NDOF,
)

# ---- the schemas -----------------------------------------------------------------------------------------

SCHEMAS: dict[str, tuple] = {
    "stiffness": (
        K("K_N", "number", "N/m", "bead-bead normal contact stiffness"),
        K("K_S", "number", "N/m", "bead-bead shear contact stiffness"),
        K("K_T", "number", "N m", "bead-bead torsional contact stiffness"),
        K("Kt_N", "number", "N/m", "bead-substrate normal stiffness K~_N"),
        K("Kt_S", "number", "N/m", "bead-substrate shear stiffness K~_S"),
        K("Kt_T", "number", "N m", "bead-substrate torsional stiffness K~_T"),
        K("eta1", "number", "1", "K_N / K_S"),
        K("eta2", "number", "1", "K~_S / K_S"),
        K("eta3", "number", "1", "K~_N / K_S"),
        K("eta4", "number", "1", "K_T / (K_S R^2)"),
        K("eta5", "number", "1", "K~_T / (K_S R^2)"),
        K("p", "number", "1", "m R^2 / I, the bead's mass distribution"),
        K("f0_Hz", "number", "Hz", "sqrt(K_S / m) / 2 pi"),
        K("mass_kg", "number", "kg", "bead mass"),
    ),
    "dispersion": _DISPERSION,
    "fit-shear": (
        K("Kt_S", "number", "N/m", "the fitted bead-substrate shear stiffness K~_S"),
        K("eta2", "number", "1", "K~_S / K_S of the fit"),
        K("gap_edge_Hz", "number", "Hz", "the lower sagittal gap edge it gives (the target, to the root finder's "
          "tolerance)"),
    ),
    "modes": (
        *_MODES_COMMON,
        K("mesh", "object", "", "the mesh", keys=(
            *_MESH_SUMMARY, K("size_mm", "number", "mm", "the element size", when="a magnet preset"),
            K("min_size_mm", "number", "mm", "the section's smallest element side (the corner grading)",
              when="--method axisymmetric"), *_USER_MESH)),
        K("f_flex1_error_estimate_rel", "number", "1",
          "f_flex1's estimated discretisation error (a solve 1.5x coarser)",
          when="a magnet preset with a flexural mode, the estimate on and its coarser mesh possible"),
        K("top", "string", "", "what sits on the magnet's top face (--top)", when="a magnet preset"),
        K("bead", "object", "", "the bead on the top face", when="a magnet preset with --top other than free", keys=(
            K("diameter_mm", "number", "mm", "bead diameter"),
            K("mass_kg", "number", "kg", "bead mass"),
            K("bond_radius_mm", "number|null", "mm", "radius of the bonded disc (null: the whole face)"),
            K("tie", "string", "", "how the bead is tied to the face"),
        )),
        _NOTE,
        K("paper_f_flex1_Hz", "object", "Hz", "the paper's FEM first flexural frequencies", when="a magnet preset",
          keys=(K("tall", "number", "Hz", "of the tall magnet"),
                K("short_4mm", "number", "Hz", "of the 4 mm magnet"))),
        K("material", "object", "", "the body's material", when="--mesh", keys=(
            K("E_GPa", "number", "GPa", "Young's modulus"),
            K("nu", "number", "1", "Poisson's ratio"),
            K("rho_kg_m3", "number", "kg/m^3", "density"),
        )),
        K("classification", "string", "", "how the modes were labelled (beam, energy, none)", when="--mesh"),
        K("axis", "string|null", "", "the beam axis or the plate normal (x, y or z); null for neither", when="--mesh"),
        K("sigma_rad2_per_s2", "number", "rad^2/s^2", "the shift of the shift-invert eigensolve", when="--mesh"),
        K("method", "string", "", "axisymmetric: the modes from the section's circumferential harmonics",
          when="--method axisymmetric"),
        K("section_order", "integer", "1", "the section's element order p", when="--method axisymmetric"),
        K("ndof_by_harmonic", "map<integer>", "count", "free DOF of each harmonic solved (ndof: the largest)",
          when="--method axisymmetric"),
    ),
    "calibrate": (
        K("height_mm", "number", "mm", "the magnet height giving the target first flexural frequency"),
        K("f_Hz", "number", "Hz", "its first flexural frequency (the target to the calibration's rtol 1e-5)"),
        _NOTE,
        K("method", "string", "", "how each height was solved (--method: 3d or axisymmetric)"),
    ),
    "convergence": (
        K("levels", "array<object>", "", "one entry per (element order, mesh size), coarse to fine", keys=(
            K("order", "integer", "1", "element order (1: P1, 2: P2)"),
            K("size_mm", "number", "mm", "element size"),
            _NDOF,
            K("wall_s", "map<number>", "s", "wall time per step; run-dependent"),
            K("f_Hz", "map<number>", "Hz", "per mode kind (flexural, torsional, axial) its frequency"),
            K("error_rel", "map<number>", "1", "per mode kind the relative error against the P2 Richardson reference"),
            K("error_exact_rel", "map<number>", "1", "the torsional frequency's error against the exact value",
              when="a torsional mode with an exact value"),
        )),
        K("reference_Hz", "map<number>", "Hz", "per mode kind the Richardson extrapolation of the P2 levels"),
        K("rate", "map<number>", "1", "per mode kind the observed convergence rate in h"),
        K("exact_Hz", "map<number>", "Hz", "exact frequencies where they exist (torsion)"),
    ),
    "compliance": (
        K("definition", "string", "", "the interface: face (the top face's average motion) or patch"),
        K("interface", "string", "", "the surface group whose compliance it is (--interface)", when="--mesh"),
        *_COMPLIANCE_DIAGONAL,
        *_COMPLIANCE_MATRIX,
        K("mesh", "object", "", "the mesh", when="--mesh", keys=(*_MESH_SUMMARY, *_USER_MESH)),
        _TIMINGS,
        K("patch_radius_mm", "number", "mm", "the load patch's radius a_p", when="--definition patch"),
        *_DYNAMIC,
    ),
    "coupled": (
        K("f0_Hz", "number", "Hz", "sqrt(K_S / m) / 2 pi, the reference frequency"),
        K("planes", "map<object>", "", "per plane (sagittal, horizontal) its bands", keys=(
            *_DISPERSION_PLANE,
            K("magnet_participation", "array<array<number>>", "1",
              "per band and wavenumber the share of the mode's kinetic energy in the magnet"),
        )),
        K("magnet", "object", "", "the reduced FEM magnet in the cell", keys=(
            K("D_mm", "number", "mm", "magnet diameter"),
            K("H_mm", "number", "mm", "magnet height"),
            K("n_modes", "integer", "count", "retained magnet modes"),
            K("modes_Hz", "array<number>", "Hz", "their frequencies"),
            K("planes", "array<string>", "", "the planes the retained modes move in"),
            K("f_flex1_Hz", "number|null", "Hz", "the magnet's first flexural frequency"),
        )),
        _NOTE,
    ),
    "complex-bands": (
        K("f_Hz", "array<number>", "Hz", "the frequencies"),
        K("k_pi_over_a", "array<array<array<number>>>", "pi/a",
          "per frequency the complex wavenumbers as [Re k, Im k]"),
        *_FEM_SUBSTRATE,
    ),
    "chain": (
        K("f_Hz", "array<number>", "Hz", "the frequencies"),
        K("velocity", "map<array<number>>", "velocity_unit", "per direction (x, y, z) |v| of the last bead"),
        _GAPS,
        K("plane", "string", "", "the plane of the drive (sagittal for x, y; horizontal for z)"),
        K("drive_kind", "string", "", "force (a unit force on bead 1) or displacement (its unit displacement)"),
        K("velocity_unit", "string", "", "the unit of velocity: m/s per N or m/s per m"),
        *_FEM_SUBSTRATE,
    ),
    "substrate": (
        K("Kt_S_contact", "number", "N/m", "contact shear stiffness"),
        K("Kt_S_eff", "number", "N/m", "shear stiffness of the contact in series with the magnet"),
        K("Kt_N_contact", "number", "N/m", "contact normal stiffness"),
        K("Kt_N_eff", "number", "N/m", "normal stiffness in series with the magnet"),
        K("Kt_T_contact", "number", "N m", "contact twist stiffness"),
        K("Kt_T_eff", "number", "N m", "twist stiffness in series with the magnet"),
        K("eta2_eff", "number", "1", "Kt_S_eff / K_S"),
        K("gap_edge_Hz", "number", "Hz", "the lower sagittal gap edge on the FEM magnet"),
        K("gap_edge_contact_only_Hz", "number", "Hz", "the same on a rigid magnet (contact stiffnesses only)"),
        K("measured_gap_edge_Hz", "number", "Hz", "the paper's measured edge"),
        K("compliance", "object", "", "the magnet's static compliance at the contact point",
          keys=_COMPLIANCE_DIAGONAL),
        _NDOF,
        _NOTE,
    ),
    "table": (
        K("rows", "integer", "count", "rows written to substrate_table.csv"),
        K("geometries", "integer", "count", "magnet geometries solved"),
        K("wall_s", "number", "s", "wall time; run-dependent"),
        K("csv", "string", "", "the table's file name in --out"),
    ),
    "force": (
        K("F_N", "number", "N", "the magnet's pull on the bead (> 0 pulls it onto the face)"),
        K("F_error_estimate_rel", "number", "1", "F_N's estimated relative error"),
        K("gap_um", "number", "um", "the gap F_N is for (0: touching, extrapolated)"),
        K("B_face_center_T", "number", "T", "B_z on the axis at the face centre, bead present"),
        K("method", "string", "", "what was solved"),
        _NDOF,
        _TIMINGS,
    ),
    "force-table": (
        K("rows", "integer", "count", "rows written to force_table.csv"),
        K("geometries", "integer", "count", "magnet geometries"),
        K("wall_s", "number", "s", "wall time; run-dependent"),
        K("csv", "string", "", "the table's file name in --out"),
        K("cached", "integer", "count", "entries read from the cache"),
    ),
    "array-force": (
        K("F_N", "number", "N", "the middle bead's pull onto its magnet (> 0 pulls it down)"),
        K("F0_N", "number|null", "N", "the middle contact's bead-bead force (> 0 the beads attract); null for one "
          "bead and the periodic cell"),
        K("F_N_per_bead", "array<number>", "N", "F of every bead, in chain order"),
        K("F0_N_per_contact", "array<number>", "N", "F0 at every contact, in chain order"),
        K("F_error_estimate_rel", "number", "1", "F_N's estimated relative error"),
        K("F0_error_estimate_rel", "number|null", "1", "F0_N's estimated relative error (null where F0_N is)"),
        K("polarity", "string", "", "alternating or equal"),
        K("beads", "integer|string", "count", "N, or periodic"),
        K("diameter_mm", "number", "mm", "magnet diameter"),
        K("height_mm", "number", "mm", "magnet height"),
        K("gap_um", "number", "um", "bead-magnet and bead-bead gap (0: touching, on Hertz flats)"),
        _NDOF,
        _TIMINGS,
    ),
    "array-force-table": (
        K("rows", "integer", "count", "rows written to array_force_table.csv"),
        K("wall_s", "number", "s", "wall time; run-dependent"),
        K("csv", "string", "", "the table's file name in --out"),
        K("figure", "string", "", "the contour figure's file name in --out"),
        K("cached", "integer", "count", "entries read from the cache"),
        K("contours_mm", "map<object>", "mm", "per polarity the (D, H) points of the target contours", keys=(
            K("F", "array<array<number>>", "mm", "[D, H] points where F = --F-target-N"),
            K("F0", "array<array<number>>", "mm", "[D, H] points where F0 = --F0-target-N"),
        )),
    ),
}

# ``run`` and ``run --dry-run``: registered here, built in the study layer for now (see the module's
# docstring); femgran run checks its object against these before printing it.
_CHECK = (
    K("name", "string", "", "the observable"),
    K("measured", "any", "", "its measured value"),
    K("predicted", "any", "", "the hypothesis' prediction"),
    K("residual_rel", "number|null", "1", "(predicted - measured) / measured"),
    K("consistent", "boolean", "", "within the observable's tolerance"),
    K("observable", "string", "", "what is compared"),
    K("kind", "string", "", "the observable's kind"),
    K("where", "string|null", "", "where it is observed"),
    K("tolerance", "number|null", "1", "the tolerance of consistency"),
    K("lattice_Hz", "number|null", "Hz", "the infinite lattice's value, beside the finite chain's"),
)
_HYPOTHESIS = "the scene computes the hypothesis test"
SCHEMAS["run"] = (
    K("scene", "string", "", "the scene's [study] name"),
    K("items", "array<string>", "", "what the plan computes", when="the scene has no hypothesis item"),
    K("magnets", "array<object>", "", "per scene magnet its hypothesis numbers (empty without the hypothesis item)",
      keys=(
          K("name", "string", "", "the magnet's name"),
          K("D_mm", "number", "mm", "diameter"),
          K("H_mm", "number", "mm", "height"),
          K("f_flex1_Hz", "number", "Hz", "first flexural frequency"),
          K("f_flex1_error_rel", "number|null", "1", "its estimated discretisation error"),
          K("Kt_S_eff", "number", "N/m", "the Hertz contact's shear stiffness in series with the magnet"),
          K("gap_edge_Hz", "object", "Hz", "the lower gap edge per contact model and substrate", keys=tuple(
              K(f"{m}_{w}", "number", "Hz", f"{m} contact, {w} magnet")
              for m in ("hertz", "rough") for w in ("rigid", "fem"))),
          K("verdict", "string", "", "the verdict, one line"),
          K("paper_f_flex1_Hz", "number|null", "Hz", "the paper's FEM first flexural frequency of this magnet"),
          K("explains", "boolean|null", "", "the dynamic gap edge meets the measured one"),
          K("Kt_S_contact", "map<number>", "N/m", "per contact model its shear stiffness"),
          K("Kt_S_eff_by_model", "map<number>", "N/m", "per contact model the stiffness in series with the magnet"),
          K("gap_edge_fitted_fem_Hz", "number|null", "Hz", "the edge of the fitted contact on the FEM magnet"),
          K("gap_edge_coupled_Hz", "number|null", "Hz", "the edge of the coupled (bead + reduced magnet) cell"),
          K("gap_edge_error_rel", "map<number>", "1", "per model the FEM edge's estimated error"),
          K("F_N", "number", "N", "the bead-magnet force used"),
          K("F_magnetic_N", "number|null", "N", "the magnetostatic FEM's force"),
          K("F_magnetic_error_rel", "number|null", "1", "its estimated error"),
          K("gap_edge_dynamic_Hz", "number|null", "Hz", "the dynamic edge the verdict uses"),
          K("gap_edge_static_Hz", "number|null", "Hz", "the static FEM edge (a diagnostic)"),
      )),
    K("measured_gap_edge_Hz", "number", "Hz", "the measured gap edge"),
    K("fitted_Kt_S", "number|null", "N/m", "the shear stiffness fitted to the measured edge (null without the "
      "hypothesis item)"),
    K("hypotheses", "array<object>", "", "the competing explanations H0-H3 and the conventions", when=_HYPOTHESIS,
      keys=(
          K("name", "string", "", "H0, H1, ..., H1/clamped, ..."),
          K("free_parameter", "object", "", "the parameter fitted", keys=(
              K("name", "string|null", "", "its name (null: the hypothesis has none)"),
              K("value", "number|null", "", "its fitted value (its unit in the name)"),
              K("range", "array<number>|null", "", "its plausible range"),
              K("in_range", "boolean", "", "the value is in it"),
          )),
          K("observables", "array<object>", "", "every observable checked at the nominal variant", keys=_CHECK),
          K("consistent", "boolean", "", "consistent with every observable"),
          K("title", "string", "", "its title"),
          K("summary", "string", "", "its summary, one line"),
          K("nominal_variant", "string", "", "the nominal variant"),
          K("fitted_range", "array<number>|null", "", "the parameter range over the variants"),
          K("variants", "array<object>", "", "the fit per variant", keys=(
              K("drive_kind", "string", "", "force or displacement"),
              K("force", "string", "", "the force model"),
              K("support", "string|null", "", "the magnet's support (null: the scene's)"),
              K("D_mm", "number|null", "mm", "the magnet diameter"),
              K("parameter", "number|null", "", "the fitted parameter"),
              K("in_range", "boolean", "", "in its plausible range"),
              K("consistent", "boolean", "", "consistent with every observable"),
              K("consistent_over", "array<array<number>>", "", "parameter intervals where it is consistent"),
              K("note", "string|null", "", "a remark"),
              K("observables", "array<object>", "", "the observables checked", keys=_CHECK),
          )),
      )),
    K("observed", "array<object>", "", "the observables", when=_HYPOTHESIS, keys=(
        K("name", "string", "", "its name"),
        K("kind", "string", "", "its kind"),
        K("measured", "any", "", "its measured value"),
        K("tolerance", "number|null", "1", "its tolerance"),
        K("magnet", "string|null", "", "the magnet it is measured on"),
        K("beads", "array<integer>", "count", "the chains it is measured on"),
        K("description", "string", "", "one line"),
    )),
    K("sweep", "array<object>", "", "the calibrated magnets of the D sweep", when=_HYPOTHESIS, keys=(
        K("magnet", "string", "", "the scene magnet"),
        K("D_mm", "number", "mm", "diameter"),
        K("support", "string", "", "support"),
        K("H_mm", "number", "mm", "the calibrated height"),
        K("f_flex1_Hz", "number", "Hz", "its first flexural frequency"),
        K("calibrated_to_Hz", "number|null", "Hz", "the calibration's target (null: not calibrated)"),
        K("gap_edge_static_Hz", "number|null", "Hz", "the static edge"),
        K("gap_edge_dynamic_Hz", "number|null", "Hz", "the dynamic edge"),
        K("F_magnetic_N", "number|null", "N", "its magnetostatic force"),
    )),
    K("finite_chain_bias", "array<object>", "", "the finite chain's edge against the lattice's", when=_HYPOTHESIS,
      keys=(
          K("model", "string", "", "the contact model"),
          K("beads", "integer", "count", "the chain's beads"),
          K("drive_kind", "string", "", "force or displacement"),
          K("chain_edge_Hz", "number|null", "Hz", "the chain's edge"),
          K("lattice_edge_Hz", "number|null", "Hz", "the lattice's edge"),
          K("bias_rel", "number|null", "1", "chain / lattice - 1"),
      )),
    K("magnet_loss_factor", "number", "1", "the magnets' loss factor", when=_HYPOTHESIS),
    K("paper_magnet", "object", "", "the magnet meeting the paper's f_flex1 and F", when="a paper-magnet search",
      keys=(
          K("f_flex1_Hz", "number", "Hz", "its target first flexural frequency"),
          K("F_N", "number", "N", "its target force"),
          K("D_mm", "number|null", "mm", "the diameter reaching both"),
          K("H_mm", "number|null", "mm", "its height"),
          K("contour", "array<object>", "", "the calibrated magnets searched", keys=(
              K("D_mm", "number", "mm", "diameter"),
              K("H_mm", "number", "mm", "height"),
              K("F_N", "number", "N", "its force"),
          )),
      )),
)
_JOINT_CHECK = (
    K("name", "string", "", "the measurement (or model claim)"),
    K("measured", "number", "", "its measured (claimed) value, in unit"),
    K("predicted", "number|null", "", "the prediction there (null: none, e.g. no ZGV)"),
    K("residual_rel", "number|null", "1", "predicted / measured - 1"),
    K("tolerance_rel", "number|null", "1", "the propagated relative tolerance (null: a band, see the report)"),
    K("consistent", "boolean", "", "within its tolerance"),
    K("unit", "string", "", "the unit of measured and predicted"),
)
_JOINT_POINT = (  # a point of the joint test's unknowns (a best point)
    K("D_mm", "number", "mm", "diameter"),
    K("H_mm", "number", "mm", "the tall magnets' height"),
    K("polarity", "string", "", "polarity"),
    K("support", "string|null", "", "support (null: rigid magnets)"),
    K("drive_kind", "string", "", "drive"),
    K("lambda_um", "number|null", "um", "λ (rough contact)"),
    K("F_N", "number", "N", "the array model's bead-magnet force there"),
    K("F0_N", "number", "N", "the array model's bead-bead force there"),
    K("failing", "array<string>", "", "the measurements failing there"),
)
_JOINT = K("joint", "object", "", "the joint test: every hypothesis on every measurement, the unknowns searched "
           "together", when="the scene has a [joint] table", keys=(
               K("answer", "string", "", "the answer in one sentence"),
               K("measurements", "array<object>", "", "what the paper measured", keys=(
                   K("name", "string", "", "F, F0, edge, dip, gaps, short-weaker"),
                   K("value", "number", "", "the measured value, in unit"),
                   K("unit", "string", "", "its unit"),
                   K("uncertainty", "number", "", "the measurement's own uncertainty, in unit"),
                   K("what", "string", "", "what and where, one line"),
               )),
               K("tolerances", "map<object>", "1", "per frequency measurement its propagated tolerance", keys=(
                   K("total_rel", "number", "1", "the tolerance (quadrature sum)"),
                   K("measurement_rel", "number", "1", "the reading's share"),
                   K("inputs", "array<object>", "", "each input's spread", keys=(
                       K("what", "string", "", "the input varied"),
                       K("rel", "number", "1", "the prediction's relative change"),
                   )),
               )),
               K("model_claims", "array<object>", "", "the paper's model numbers (not constraints)", keys=(
                   K("name", "string", "", "the claim"),
                   K("value", "number", "", "its value, in unit"),
                   K("unit", "string", "", "its unit"),
                   K("what", "string", "", "what it is"),
               )),
               K("hypotheses", "array<object>", "", "H0-H3", keys=(
                   K("name", "string", "", "H0, H1, H2, H3"),
                   K("title", "string", "", "what it says"),
                   K("judged", "boolean", "", "judged in this run (H1, H3 need the FEM magnets)"),
                   K("note", "string", "", "why not judged"),
                   K("consistent", "boolean", "", "some point of the unknowns meets every measurement"),
                   K("summary", "string", "", "one sentence"),
                   K("region", "object", "", "the consistent region", keys=(
                       K("D_mm", "array<number>|null", "mm", "its D range"),
                       K("H_mm", "array<number>|null", "mm", "its H range"),
                       K("lambda_um", "array<number>|null", "um", "its λ range (rough contact)"),
                       K("at_grid_edge", "array<string>", "", "the grid's bounds it reaches (it may continue beyond)"),
                       K("variants", "array<object>", "", "the polarity, support and drive it holds under", keys=(
                           K("polarity", "string", "", "alternating or equal"),
                           K("support", "string|null", "", "clamped or glue (null: rigid magnets)"),
                           K("drive_kind", "string", "", "force, displacement or transducer-bead"),
                       )),
                   )),
                   K("lambda_fitted_um", "array<number>|null", "um", "the λ the edge fit gives over the grid"),
                   K("chain_dips", "array<object>", "", "the finite chains' dip readings at the best point (not "
                     "judged)", keys=(
                         K("beads", "integer", "count", "the chain"),
                         K("window_rel", "number", "1", "the window's half-width around the measured dip"),
                         K("f_Hz", "number|null", "Hz", "the dip read (null: none in the window)"),
                     )),
                   K("loss_sweep", "array<object>", "", "the chain's loss factor swept at the best point's "
                     "nearest grid point (no measurement fixes it)", keys=(
                         K("loss_factor", "number", "1", "the chain's hysteretic loss factor"),
                         K("lambda_um", "number|null", "um", "λ fitted to the edge there (rough contact)"),
                         K("edge_Hz", "number|null", "Hz", "the 5-bead first resonance"),
                         K("zgv_Hz", "number|null", "Hz", "the lattice's ZGV gap edge near the dip"),
                         K("n_gaps", "integer|null", "count", "closed stop bands (narrower than 2x the loss left out)"),
                         K("short_drop_rel", "number|null", "1", "the 4 mm magnets' edge against Hertz's, relative"),
                         K("failing", "array<string>", "", "the measurements failing there"),
                     )),
                   K("without_forces", "object|null", "", "the same search without the F and F0 measurements (the "
                     "weakest assumption)", keys=(
                         K("consistent", "boolean", "", "every other measurement holds somewhere"),
                         K("summary", "string|null", "", "one sentence"),
                         K("D_mm", "array<number>|null", "mm", "its D range"),
                         K("H_mm", "array<number>|null", "mm", "its H range"),
                         K("lambda_um", "array<number>|null", "um", "its λ range"),
                         K("at_grid_edge", "array<string>", "", "the grid's bounds it reaches"),
                         K("best", "object", "", "its best point", keys=_JOINT_POINT),
                     )),
                   K("best", "object|null", "", "its best point", keys=_JOINT_POINT + (
                       K("checks", "array<object>", "", "every measurement there", keys=_JOINT_CHECK),
                       K("model_claims", "array<object>", "", "the paper's fitted-model gaps there", keys=_JOINT_CHECK),
                   )),
               )),
               K("discriminators", "array<object>", "", "measurements that would tell the survivors apart", keys=(
                   K("name", "string", "", "the measurement"),
                   K("what", "string", "", "what it is"),
                   K("predicted_Hz", "map<number|null>", "Hz", "per hypothesis its prediction"),
                   K("spread_rel", "number|null", "1", "(max - min) / mean"),
                   K("separates", "boolean", "", "more than twice the edge tolerance, at the best points and over "
                     "the regions"),
                   K("predicted_range_Hz", "map<object>", "Hz", "per hypothesis its predictions over the fine points "
                     "of its region, interpolated from the grid points around it", keys=(
                         K("lowest", "number|null", "Hz", "the lowest (null: no point predicted)"),
                         K("highest", "number|null", "Hz", "the highest"),
                         K("points", "integer", "", "the region's fine points with a prediction"),
                         K("region_points", "integer", "", "the region's fine points"),
                     )),
                   K("separation_rel", "number|null", "1", "the narrowest gap between two hypotheses' ranges over "
                     "that pair's mean (<= 0: they overlap; null: fewer than two ranges, or a point unpredicted)"),
               )),
               K("grid", "object", "", "the exact-solve grid", keys=(
                   K("D_mm", "array<number>", "mm", "diameters"),
                   K("H_mm", "array<number>", "mm", "the tall magnets' heights"),
                   K("polarities", "array<string>", "", "polarities"),
                   K("drive_kinds", "array<string>", "", "drives"),
               )),
           ))
SCHEMAS["run"] = SCHEMAS["run"] + (_JOINT,)
SCHEMAS["run --dry-run"] = (
    K("scene", "string", "", "the scene's [study] name"),
    K("items", "array<string>", "", "what the plan computes"),
    K("planes", "array<string>", "", "the planes"),
    K("f_cutoff_Hz", "number", "Hz", "the modal cut-off of the magnet solves"),
    K("fem_jobs", "array<object>", "", "the finite-element solves", keys=(
        K("role", "string", "", "what the solve is for"),
        K("label", "string", "", "its magnet or variant"),
        K("D_mm", "number", "mm", "diameter"),
        K("H_mm", "number", "mm", "height"),
        K("mesh_size_mm", "number", "mm", "element size (the section's largest side when solved by harmonics)"),
        K("method", "string", "", "3d or axisymmetric (by harmonics on the section)"),
        K("f_cutoff_Hz", "number", "Hz", "its modal cut-off"),
        K("cached", "boolean", "", "found in the result cache"),
        K("key", "string", "", "its cache key"),
    )),
    K("lattice_steps", "array<string>", "", "the lattice steps, one line each"),
)


# ---- checking ------------------------------------------------------------------------------------------------

def keys(command: str) -> tuple:
    """The top-level key names of ``command``'s object, in the order they are emitted."""
    return tuple(k.name for k in SCHEMAS[command])


def _split(type_: str) -> list:
    """Alternatives of a type at the top level (``array<number>|null`` -> ``array<number>``, ``null``)."""
    parts, depth, cur = [], 0, ""
    for c in type_:
        depth += (c == "<") - (c == ">")
        if c == "|" and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += c
    return parts + [cur]


def _scalar_ok(t: str, v) -> bool:
    if t == "any":
        return True
    if t == "null":
        return v is None
    if t == "boolean":
        return isinstance(v, bool)
    if t == "integer":
        return isinstance(v, int) and not isinstance(v, bool)
    if t == "number":
        return isinstance(v, (int, float)) and not isinstance(v, bool)
    if t == "string":
        return isinstance(v, str)
    raise ValueError(f"unknown JSON type {t!r}")


def _walk(type_, value, sub, path, types, errors, seen):
    """Check ``value`` against ``type_`` (and the object keys ``sub``); collect errors and the key paths seen."""
    if value is None and "null" in _split(type_):
        return
    alts = [a for a in _split(type_) if a != "null"]
    for t in alts:
        if t.startswith("array<"):
            if isinstance(value, list):
                for v in value:
                    _walk(t[6:-1], v, sub, path + "[]", types, errors, seen)
                return
        elif t.startswith("map<"):
            if isinstance(value, dict):
                for k, v in value.items():
                    _walk(t[4:-1], v, sub, path + ".*", types, errors, seen)
                return
        elif t == "object":
            if isinstance(value, dict):
                _object(value, sub, path, types, errors, seen)
                return
        elif _scalar_ok(t, value):
            return
    if types:
        errors.append(f"{path}: {type(value).__name__} is not {type_}")


def _object(obj, schema, path, types, errors, seen):
    listed = {k.name: k for k in schema}
    for name in obj:
        if name not in listed:
            errors.append(f"{path}.{name}: not in the schema")
    for k in schema:
        if k.name not in obj:
            if k.when is None:
                errors.append(f"{path}.{k.name}: missing (always present)")
            continue
        seen.add(f"{path}.{k.name}")
        _walk(k.type, obj[k.name], k.keys, f"{path}.{k.name}", types, errors, seen)


def _check(command, obj, types):
    if command not in SCHEMAS:
        raise ContractError(f"no JSON schema for command {command!r}")
    errors, seen = [], set()
    if not isinstance(obj, dict):
        errors.append(f"$: {type(obj).__name__} is not an object")
    else:
        _object(obj, SCHEMAS[command], "$", types, errors, seen)
    if errors:
        raise ContractError(f"femgran {command} --json does not match its schema (femgran/cli/json_output.py): "
                            + "; ".join(errors[:8]) + (f" (and {len(errors) - 8} more)" if len(errors) > 8 else ""))
    return seen


def check_keys(command: str, obj) -> None:
    """Raise :class:`ContractError` unless ``obj``'s keys are those of ``command``'s schema, at every depth.

    Every key of ``obj`` must be listed; every listed key that is always present (``when`` None) must
    be there. The values' types are not checked (``obj`` may hold numpy scalars before it is printed).
    """
    _check(command, obj, types=False)


def check(command: str, obj) -> None:
    """:func:`check_keys` and the JSON types of every value (of a parsed ``--json`` output)."""
    _check(command, obj, types=True)


def emitted_paths(command: str, obj) -> set:
    """The schema key paths (``$.planes.*.zgv[].band``) ``obj`` holds; it is checked first."""
    return _check(command, obj, types=False)


def schema_paths(command: str) -> set:
    """Every key path ``command``'s schema lists."""
    out = set()

    def walk(schema, path):
        for k in schema:
            p = f"{path}.{k.name}"
            out.add(p)
            inner = k.type
            for alt in _split(inner):
                if alt != "null":
                    inner = alt
            while inner.startswith(("array<", "map<")):
                p += "[]" if inner.startswith("array<") else ".*"
                inner = inner[inner.index("<") + 1:-1]
            if k.keys:
                walk(k.keys, p)

    walk(SCHEMAS[command], "$")
    return out


def describe(command: str) -> str:
    """``command``'s schema as text: one line per key (nested keys indented)."""
    lines = [f"femgran {command} --json"]

    def walk(schema, depth):
        for k in schema:
            unit = f" [{k.unit}]" if k.unit else ""
            when = f" (when {k.when})" if k.when else ""
            lines.append(f"{'  ' * depth}{k.name}: {k.type}{unit} -- {k.meaning}{when}")
            walk(k.keys, depth + 1)

    walk(SCHEMAS[command], 1)
    return "\n".join(lines)


# ---- the builders --------------------------------------------------------------------------------------------

def stiffness(setup) -> dict:
    """``stiffness``: a :class:`~femgran.lattice.contact.ChainSetup`'s stiffnesses, ratios, f0 and mass."""
    return {"K_N": setup.K_N, "K_S": setup.K_S, "K_T": setup.K_T,
            "Kt_N": setup.Kt_N, "Kt_S": setup.Kt_S, "Kt_T": setup.Kt_T,
            "eta1": setup.eta1, "eta2": setup.eta2, "eta3": setup.eta3,
            "eta4": setup.eta4, "eta5": setup.eta5, "p": setup.p,
            "f0_Hz": setup.f0_Hz, "mass_kg": setup.mass}


def dispersion(disp, setup, planes) -> dict:
    """``dispersion``: per plane of a :class:`~femgran.lattice.analysis.Dispersion` k, f, gaps and ZGV points."""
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


def fit_shear(Kt_S: float, fitted, gap_edge_Hz: float) -> dict:
    """``fit-shear``: the fitted K~_S, its eta2 (``fitted``: the chain with it) and the edge it gives."""
    return {"Kt_S": Kt_S, "eta2": fitted.eta2, "gap_edge_Hz": gap_edge_Hz}


def _mode_records(modes, rotation_residuals) -> list:
    return [{"f_Hz": r["f_Hz"], "kind": r["kind"], "polarisation": r["polarisation"], "residual": r["residual"],
             "rotation_residual": rr} for r, rr in zip(modes.records(), rotation_residuals)]


def modes_magnet(modes, model, spec, timings, rotation_residuals, *, f_flex1_error_rel=None, note=None) -> dict:
    """``modes`` of a magnet preset: a :class:`~femgran.fem.modes.Modes` of ``spec``'s model."""
    out = {"modes": _mode_records(modes, rotation_residuals), "ndof": model.ndof,
           "mesh": dict(model.mesh.summary(), size_mm=spec.cylinder().mesh_size * 1e3), "timings_s": timings,
           "backend": modes.backend, "orthogonality_error": modes.orthogonality_error}
    if "flexural" in modes.kinds:
        out["f_flex1_Hz"] = modes.first_flexural_Hz()
        if f_flex1_error_rel is not None:
            out["f_flex1_error_estimate_rel"] = f_flex1_error_rel
    return _magnet_tail(out, spec, note)


def _magnet_tail(out: dict, spec, note) -> dict:
    """The keys every ``modes`` of a magnet preset ends with: ``top`` (and ``bead``), ``note``, the paper's f1."""
    out["top"] = spec.top
    if spec.top != "free":
        body = spec.bead_body()
        out["bead"] = {"diameter_mm": spec.bead_diameter * 1e3, "mass_kg": body.mass,
                       "bond_radius_mm": None if spec.bond_radius is None else spec.bond_radius * 1e3,
                       "tie": "rigid" if spec.top == "bead-bonded" else "point mass on the face-averaged translation"}
    if note:
        out["note"] = note
    out["paper_f_flex1_Hz"] = {"tall": paper.TALL_FLEX1_HZ, "short_4mm": paper.SHORT_FLEX1_HZ}
    return out


def modes_axisymmetric(modes, spec, timings, backend: str, *, f_flex1_error_rel=None, note=None) -> dict:
    """``modes --method axisymmetric``: an :class:`~femgran.fem.axisymmetric.AxisymmetricModes` of ``spec``.

    The keys of :func:`modes_magnet` (``ndof``: the largest harmonic's free DOF), with ``method``,
    ``section_order`` and ``ndof_by_harmonic``; each mode record carries its ``harmonic``.
    """
    # nothing is rotated: each harmonic's cos and sin families are the x and z modes already
    out = {"modes": [dict(r, rotation_residual=None) for r in modes.records()], "ndof": max(modes.ndof.values()),
           "ndof_by_harmonic": {str(n): d for n, d in modes.ndof.items()}, "mesh": modes.mesh.summary(),
           "timings_s": timings, "backend": backend, "orthogonality_error": modes.orthogonality_error,
           "method": "axisymmetric", "section_order": modes.order}
    if "flexural" in modes.kinds:
        out["f_flex1_Hz"] = modes.first_flexural_Hz()
        if f_flex1_error_rel is not None:
            out["f_flex1_error_estimate_rel"] = f_flex1_error_rel
    return _magnet_tail(out, spec, note)


def modes_mesh(modes, model, mesh: dict, timings, rotation_residuals) -> dict:
    """``modes --mesh``: the modes of a user's body (``mesh``: its summary with groups and supports)."""
    material = next(iter(model.materials.values()))
    out = {"modes": _mode_records(modes, rotation_residuals), "ndof": model.ndof, "mesh": mesh,
           "material": {"E_GPa": material.E / 1e9, "nu": material.nu, "rho_kg_m3": material.rho},
           "classification": modes.classification, "axis": modes.axis, "sigma_rad2_per_s2": modes.sigma,
           "timings_s": timings, "backend": modes.backend, "orthogonality_error": modes.orthogonality_error}
    if "flexural" in modes.kinds:
        out["f_flex1_Hz"] = modes.first_flexural_Hz()
    return out


def calibrate(height_m: float, f_Hz: float, note=None) -> dict:
    """``calibrate``: the height found [m] and its first flexural frequency."""
    out = {"height_mm": height_m * 1e3, "f_Hz": f_Hz}
    if note:
        out["note"] = note
    return out


def convergence(study) -> dict:
    """``convergence``: a :class:`~femgran.fem.convergence.ConvergenceStudy`'s levels and references."""
    rows = []
    for lv in study.levels:
        r = {"order": lv.element_order, "size_mm": lv.mesh_size * 1e3, "ndof": lv.ndof, "wall_s": lv.wall_s,
             "f_Hz": lv.f_Hz, "error_rel": {k: study.error(lv, k) for k in lv.f_Hz if k in study.reference_Hz}}
        if "torsional" in lv.f_Hz and "torsional" in study.exact_Hz:
            r["error_exact_rel"] = {"torsional": study.error(lv, "torsional", "exact")}
        rows.append(r)
    return {"levels": rows, "reference_Hz": study.reference_Hz, "rate": study.rate, "exact_Hz": study.exact_Hz}


def _diagonal(ic, C) -> dict:
    return {k: float(v) for k, v in ic.diagonal(C).items()}


def _dynamic(ic, freqs) -> dict:
    if not freqs:
        return {}
    return {"dynamic": [dict(f_Hz=f, **_diagonal(ic, c)) for f, c in zip(freqs, ic.dynamic(freqs))],
            "dynamic_valid_below_Hz": ic.valid_below_Hz, "n_modes": int(ic.omega.size)}


_INTERFACE_DOFS = ["u_x", "u_y", "u_z", "theta_y"]


def compliance_magnet(ic, model, definition: str, timings, freqs=(), patch_radius_mm=None) -> dict:
    """``compliance`` of a magnet preset: an :class:`~femgran.fem.compliance.InterfaceCompliance`, static and C(f)."""
    C = ic.matrix
    out = {"definition": definition, **_diagonal(ic, C), "matrix": C.tolist(), "offdiagonal_rel": ic.offdiagonal_rel(),
           "interface_dofs": list(_INTERFACE_DOFS), "ndof": model.ndof, "timings_s": timings}
    if definition == "patch":
        out["patch_radius_mm"] = patch_radius_mm
    out.update(_dynamic(ic, list(freqs)))
    return out


def compliance_mesh(ic, model, interface: str, mesh: dict, timings, freqs=()) -> dict:
    """``compliance --mesh``: the face compliance of a user's body's surface group ``interface``."""
    C = ic.matrix
    out = {"definition": "face", "interface": interface, **_diagonal(ic, C), "matrix": C.tolist(),
           "offdiagonal_rel": ic.offdiagonal_rel(), "interface_dofs": list(_INTERFACE_DOFS), "ndof": model.ndof,
           "mesh": mesh, "timings_s": timings}
    out.update(_dynamic(ic, list(freqs)))
    return out


def substrate(eff, chain, ic, ndof: int, *, gap_edge_Hz: float, gap_edge_contact_only_Hz: float,
              note=None) -> dict:
    """``substrate``: an :class:`~femgran.coupling.substrate.EffectiveSubstrate`, the chain on it and the edges."""
    out = {"Kt_S_contact": eff.Kt_S_contact, "Kt_S_eff": eff.Kt_S_eff, "Kt_N_contact": eff.Kt_N_contact,
           "Kt_N_eff": eff.Kt_N_eff, "Kt_T_contact": eff.Kt_T_contact, "Kt_T_eff": eff.Kt_T_eff,
           "eta2_eff": chain.eta2, "gap_edge_Hz": gap_edge_Hz, "gap_edge_contact_only_Hz": gap_edge_contact_only_Hz,
           "measured_gap_edge_Hz": paper.MEASURED_GAP_EDGE_HZ, "compliance": ic.diagonal(ic.matrix), "ndof": ndof}
    if note:
        out["note"] = note
    return out


def table(n_rows: int, n_geometries: int, wall_s: float, csv: str) -> dict:
    """``table``: what was written."""
    return {"rows": n_rows, "geometries": n_geometries, "wall_s": wall_s, "csv": csv}


def coupled(disp, setup, planes, participation, spec, reduced, f_flex1_Hz, note=None) -> dict:
    """``coupled``: the dispersion of the bead + reduced-magnet cell, the magnet's share of each mode, the magnet.

    ``participation``: (k, modes) kinetic-energy shares of the magnet (``magnet_participation(disp.bands)``).
    """
    out = dispersion(disp, setup, planes)
    for p in planes:
        out["planes"][p]["magnet_participation"] = participation[:, disp.bands.plane_columns(p)].T.tolist()
    out["magnet"] = {"D_mm": spec.diameter * 1e3, "H_mm": spec.height * 1e3, "n_modes": reduced.n_modes,
                     "modes_Hz": (reduced.omega / (2 * math.pi)).tolist(),
                     "planes": list(reduced.planes), "f_flex1_Hz": f_flex1_Hz}
    if note:
        out["note"] = note
    return out


def fem_substrate(model, ic) -> dict:
    """The keys ``complex-bands`` and ``chain`` add with ``--substrate fem``: the magnet model and C(f)'s range."""
    return {"magnet_ndof": model.ndof, "magnet_modes": int(ic.omega.size), "valid_below_Hz": ic.valid_below_Hz}


def complex_bands(f_Hz, cb, fem=None) -> dict:
    """``complex-bands``: a :class:`~femgran.lattice.complex.ComplexBands`' k(f) as [Re, Im] pairs."""
    return {"f_Hz": list(f_Hz), "k_pi_over_a": [[[float(z.real), float(z.imag)] for z in kk]
                                                for kk in cb.k_pi_over_a()], **(fem or {})}


def velocity_unit(drive_kind: str) -> str:
    """The unit of a chain spectrum's velocity: per unit force or per unit displacement of bead 1."""
    return "m/s per N" if drive_kind == "force" else "m/s per m"


def chain(f_Hz, spectrum, gaps, plane: str, drive_kind: str, fem=None) -> dict:
    """``chain``: a :class:`~femgran.lattice.chain.ChainSpectrum`'s last-bead velocity and the predicted gaps."""
    return {"f_Hz": list(f_Hz), "velocity": {a: v.tolist() for a, v in spectrum.velocity.items()},
            "gaps_Hz": [[float(lo), float(hi)] for lo, hi in gaps], "plane": plane, "drive_kind": drive_kind,
            "velocity_unit": velocity_unit(drive_kind), **(fem or {})}


def force(r) -> dict:
    """``force``: a :class:`~femgran.fem.magnetostatics.ForceResult`."""
    return {k: getattr(r, k) for k in keys("force")}


def force_table(n_rows: int, wall_s: float, csv: str, n_cached: int) -> dict:
    """``force-table``: what was written (one row per geometry)."""
    return {"rows": n_rows, "geometries": n_rows, "wall_s": wall_s, "csv": csv, "cached": n_cached}


def array_force(r) -> dict:
    """``array-force``: an :class:`~femgran.fem.magnetostatics.array.ArrayForceResult`."""
    out = {k: getattr(r, k) for k in keys("array-force")}
    out["F_N_per_bead"], out["F0_N_per_contact"] = list(r.F_N_per_bead), list(r.F0_N_per_contact)
    return out


def array_force_table(n_rows: int, wall_s: float, csv: str, figure: str, n_cached: int, contours: dict) -> dict:
    """``array-force-table``: what was written; ``contours``: per polarity {"F", "F0"} -> [(D_mm, H_mm), ...]."""
    return {"rows": n_rows, "wall_s": wall_s, "csv": csv, "figure": figure, "cached": n_cached,
            "contours_mm": {pol: {k: [list(x) for x in v] for k, v in c.items()} for pol, c in contours.items()}}


# ----------------------------------------------------------------------------- run and run --dry-run


def run(result) -> dict:
    """``femgran run --json`` of a :class:`~femgran.study.run.StudyResult` (keys fixed by issue 6; the
    hypothesis test's by issue 14; the rest are additions, each in :data:`SCHEMAS` ``["run"]``)."""
    hyp = result.hypothesis
    scene = result.plan.scene
    if hyp is None:
        return {"scene": scene.study.name, "items": list(result.plan.items), "magnets": [],
                "measured_gap_edge_Hz": scene.study.measured_gap_edge_Hz, "fitted_Kt_S": None}
    mags = []
    for r in hyp.magnets:
        by = {c.model: c for c in r.contacts}
        mags.append({
            "name": r.name, "D_mm": r.D_mm, "H_mm": r.H_mm,
            "f_flex1_Hz": r.f_flex1_Hz, "f_flex1_error_rel": r.f_flex1_error_rel,
            "Kt_S_eff": by["hertz"].Kt_S_eff,
            "gap_edge_Hz": {f"{m}_{where}": getattr(by[m], f"edge_{where}_Hz")
                            for m in ("hertz", "rough") for where in ("rigid", "fem")},
            "verdict": r.verdict,
            # additions
            "paper_f_flex1_Hz": r.paper_f_flex1_Hz, "explains": r.explains,
            "Kt_S_contact": {m: c.Kt_S_contact for m, c in by.items()},
            "Kt_S_eff_by_model": {m: c.Kt_S_eff for m, c in by.items()},
            "gap_edge_fitted_fem_Hz": by["fitted"].edge_fem_Hz, "gap_edge_coupled_Hz": r.gap_edge_coupled_Hz,
            "gap_edge_error_rel": {f"{m}_fem": c.edge_fem_error_rel for m, c in by.items()
                                   if c.edge_fem_error_rel is not None},
            "F_N": r.F_N, "F_magnetic_N": r.F_magnetic_N, "F_magnetic_error_rel": r.F_magnetic_error_rel,
            "gap_edge_dynamic_Hz": r.gap_edge_dynamic_Hz, "gap_edge_static_Hz": by["hertz"].edge_fem_Hz,
        })
    out = {"magnets": mags, "measured_gap_edge_Hz": hyp.measured_gap_edge_Hz, "fitted_Kt_S": hyp.fitted_Kt_S,
           "scene": scene.study.name}
    ex = result.explanations
    if ex is not None:
        out.update(_explanations(ex))
    if result.joint is not None:
        out["joint"] = _joint(result.joint)
    pm = hyp.paper_magnet
    if pm is not None:
        out["paper_magnet"] = {"f_flex1_Hz": pm.f_target_Hz, "F_N": pm.F_target_N, "D_mm": pm.D_at_target_mm,
                               "H_mm": pm.H_at_target_mm,
                               "contour": [{"D_mm": d, "H_mm": h, "F_N": f} for d, h, f in zip(
                                   pm.D_mm.tolist(), pm.H_mm.tolist(), pm.F_N.tolist())]}
    return out


def _value(x):
    if isinstance(x, (bool, int, str)) or x is None:
        return x
    return float(x)


def _checks(checks) -> list:
    return [{"name": c.name, "measured": _value(c.measured), "predicted": _value(c.predicted),
             "residual_rel": _value(c.residual_rel), "consistent": bool(c.consistent),
             # additions
             "observable": c.observable, "kind": c.kind, "where": c.where, "tolerance": c.tolerance,
             "lattice_Hz": _value(c.lattice_Hz)} for c in checks]


def _explanations(ex) -> dict:
    """The ``hypotheses`` list (keys fixed by issue 14) and the sweep, observables and chain bias (additions)."""
    hyps = []
    for v in ex.verdicts:
        nom = v.nominal
        hyps.append({
            "name": v.name,
            "free_parameter": {"name": v.parameter_name, "value": nom.parameter,
                               "range": None if v.plausible_range is None else list(v.plausible_range),
                               "in_range": bool(nom.in_range)},
            "observables": _checks(nom.checks),
            "consistent": bool(v.consistent),
            # additions
            "title": v.title, "summary": v.summary(), "nominal_variant": nom.variant.describe(),
            "fitted_range": None if v.fitted_range() is None else list(v.fitted_range()),
            "variants": [{"drive_kind": f.variant.drive_kind, "force": f.variant.force.describe(), "support": f.variant.support,
                          "D_mm": f.variant.D_mm, "parameter": f.parameter, "in_range": bool(f.in_range),
                          "consistent": bool(f.consistent), "consistent_over": [list(i) for i in f.consistent_over],
                          "note": f.note, "observables": _checks(f.checks)} for f in v.fits],
        })
    return {"hypotheses": hyps,
            "observed": [{"name": o.name, "kind": o.kind, "measured": _value(o.measured),
                          "tolerance": o.tolerance, "magnet": o.magnet, "beads": list(o.beads),
                          "description": o.describe()} for o in ex.observables],
            "sweep": [{"magnet": s.magnet, "D_mm": s.D_mm, "support": s.support, "H_mm": s.H_mm,
                       "f_flex1_Hz": s.f_flex1_Hz, "calibrated_to_Hz": s.calibrated_to_Hz,
                       "gap_edge_static_Hz": s.edge_static_Hz, "gap_edge_dynamic_Hz": s.edge_dynamic_Hz,
                       "F_magnetic_N": s.F_magnetic_N} for s in ex.sweep],
            "finite_chain_bias": [{"model": b.model, "beads": b.n_beads, "drive_kind": b.drive_kind,
                                   "chain_edge_Hz": b.chain_edge_Hz, "lattice_edge_Hz": b.lattice_edge_Hz,
                                   "bias_rel": b.bias_rel} for b in ex.bias],
            "magnet_loss_factor": ex.magnet_loss_factor}


def _joint_check(c) -> dict:
    return {"name": c.name, "measured": _value(c.measured), "predicted": _value(c.predicted),
            "residual_rel": _value(c.residual_rel), "tolerance_rel": _value(c.tolerance_rel),
            "consistent": bool(c.consistent), "unit": c.unit}


def _joint_point(b) -> dict:
    return {"D_mm": b.D_mm, "H_mm": b.H_mm, "polarity": b.polarity, "support": b.support, "drive_kind": b.drive_kind,
            "lambda_um": b.lambda_um, "F_N": b.F_N, "F0_N": b.F0_N, "failing": list(b.failing)}


def _joint(jt) -> dict:
    """The ``joint`` object of ``femgran run --json``: the answer sentence, the measurements with their
    tolerances, and per hypothesis its consistent region, best point and model-claim checks."""
    def rng(x):
        return None if x is None else [float(x[0]), float(x[1])]

    hyps = []
    for reg in jt.regions:
        b = reg.best
        hyps.append({
            "name": reg.name, "title": reg.title, "judged": reg.judged, "note": reg.note,
            "consistent": reg.consistent, "summary": reg.summary(),
            "region": {"D_mm": rng(reg.D_range_mm), "H_mm": rng(reg.H_range_mm),
                       "lambda_um": rng(reg.lambda_range_um), "at_grid_edge": list(reg.at_edge),
                       "variants": [{"polarity": p, "support": s, "drive_kind": k} for p, s, k in reg.variants]},
            "lambda_fitted_um": rng(reg.lambda_fitted_um),
            "chain_dips": [{"beads": d.beads, "window_rel": d.window_rel, "f_Hz": _value(d.f_Hz)}
                           for d in reg.chain_dips],
            "loss_sweep": [{"loss_factor": lp.loss_factor, "lambda_um": _value(lp.lambda_um),
                            "edge_Hz": _value(lp.edge_Hz), "zgv_Hz": _value(lp.zgv_Hz), "n_gaps": lp.n_gaps,
                            "short_drop_rel": _value(lp.short_drop_rel), "failing": list(lp.failing)}
                           for lp in reg.loss_sweep],
            "without_forces": None if reg.without_forces is None else {
                "consistent": reg.without_forces.any, "summary": reg.summary_without_forces(),
                "D_mm": rng(reg.without_forces.D_range_mm), "H_mm": rng(reg.without_forces.H_range_mm),
                "lambda_um": rng(reg.without_forces.lambda_range_um),
                "at_grid_edge": list(reg.without_forces.at_edge),
                "best": _joint_point(reg.without_forces.best)},
            "best": None if b is None else {
                **_joint_point(b), "checks": [_joint_check(c) for c in b.checks],
                "model_claims": [_joint_check(c) for c in b.claims]},
        })
    return {
        "answer": jt.sentence(),
        "measurements": [{"name": m.name, "value": m.value, "unit": m.unit, "uncertainty": m.uncertainty,
                          "what": m.what} for m in jt.measurements],
        "tolerances": {n: {"total_rel": t.total_rel, "measurement_rel": t.measurement_rel,
                           "inputs": [{"what": w, "rel": r} for w, r in t.inputs]} for n, t in jt.tolerances.items()},
        "model_claims": [{"name": c.name, "value": c.value, "unit": c.unit, "what": c.what} for c in jt.claims],
        "hypotheses": hyps,
        "discriminators": [{"name": d.name, "what": d.what,
                            "predicted_Hz": {h: _value(v) for h, v in d.predicted_Hz},
                            "spread_rel": _value(d.spread_rel), "separates": d.separates,
                            "predicted_range_Hz": {h: {"lowest": _value(lo), "highest": _value(hi), "points": n,
                                                       "region_points": total}
                                                   for h, lo, hi, n, total in d.predicted_range_Hz},
                            "separation_rel": _value(d.separation_rel)}
                           for d in jt.discriminators],
        "grid": {"D_mm": [float(x) for x in jt.settings.diameters_mm], "H_mm": [float(x) for x in jt.settings.heights_mm],
                 "polarities": list(jt.polarities), "drive_kinds": list(jt.drive_kinds)},
    }


def dry_run(plan) -> dict:
    """``femgran run --dry-run --json`` of a :class:`~femgran.study.plan.Plan`."""
    return {"scene": plan.scene.study.name, "items": list(plan.items), "planes": list(plan.planes),
            "f_cutoff_Hz": plan.f_cutoff_Hz,
            "fem_jobs": [{"role": j.role, "label": j.label, "D_mm": j.spec.diameter * 1e3,
                          "H_mm": j.spec.height * 1e3, "mesh_size_mm": j.mesh_size * 1e3, "method": j.method,
                          "f_cutoff_Hz": j.f_cutoff_Hz, "cached": j.cached, "key": j.key}
                         for j in plan.fem_jobs],
            "lattice_steps": list(plan.lattice_steps)}
