"""Scenes: one study described in a TOML file, parsed into frozen dataclasses and validated.

A scene has the tables ``[study]`` (what to compute, planes, frequency range),
``[beads]``, ``[contacts]``, ``[[magnets]]`` (one table per magnet geometry; needed
when something is computed on the FEM magnets) and the optional ``[mesh]``,
``[chain]``, ``[map]`` and ``[table]``. Every key carries its unit in its name
(``height_mm``, ``F_N``, ``f_range_Hz``). An unknown key, a key without its unit,
a wrong type, an impossible value or a missing table raises :class:`SceneError`
with the file, the line and the key. ``scenes/paper.toml`` is the paper's study.

This module imports only the standard library and femgran's base (materials, paper, limits): reading a
scene never imports the finite-element stack. The generic TOML reading (key lines,
typed values, the wording of errors) is in :mod:`femgran.study._toml`.

Examples
--------
>>> s = parse_scene('''
... [study]
... compute = ["dispersion"]
... planes = ["sagittal"]
... [beads]
... diameter_mm = 15.875
... [contacts]
... F0_N = 4.0
... F_N = 10.0
... ''', name="tiny")
>>> s.study.compute, s.beads.diameter_mm, s.magnets
(('dispersion',), 15.875, ())
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from .. import paper
from .._io import read_user_text
from ..limits import (ASPECT_RANGE, BEAD_DIAMETER_RANGE_MM, LOSS_FACTOR_MAX, LOSS_FACTOR_REASON, MAX_FREQUENCIES,
                      MAX_FREQUENCY_HZ, MAX_SCENE_MAGNETS, P_RANGE, P_REASON)
from ..materials import NDFEB, STEEL_440C, Material
from ._toml import SceneError, _key_lines, _known, _load, _Reader, _table_reader
from .measurements import JointSettings, parse_joint
from .observables import HypothesesSettings, Observable, parse_hypotheses, parse_observed

__all__ = [
    "SceneError", "Scene", "StudySpec", "BeadsSpec", "ContactsSpec", "MagnetEntry", "MeshSettings",
    "ChainSettings", "MapSettings", "TableSettings", "Observable", "HypothesesSettings", "COMPUTE_ITEMS", "FEM_ITEMS", "load_scene",
    "parse_scene", "default_scene_path", "scenes_dir", "short_height_mm",
]

#: What a scene can ask for.
COMPUTE_ITEMS = ("stiffness", "magnet-modes", "compliance", "substrate-table", "dispersion",
                 "coupled-dispersion", "complex-bands", "chain-spectrum", "hypothesis")
#: Items that need the FEM magnets ([[magnets]]); complex bands and chain spectra use them when given.
FEM_ITEMS = ("magnet-modes", "compliance", "substrate-table", "coupled-dispersion", "hypothesis")
PLANES = ("sagittal", "horizontal")


# ----------------------------------------------------------------------------- the dataclasses


@dataclass(frozen=True)
class StudySpec:
    """``[study]``: what to compute and over which range."""

    compute: tuple
    name: str = "scene"
    title: str = ""
    planes: tuple = PLANES
    f_range_Hz: tuple = (100.0, 15000.0)
    n_frequencies: int = 1500
    nk: int = 201
    measured_gap_edge_Hz: float = paper.MEASURED_GAP_EDGE_HZ
    verdict_tolerance: float = 0.05


@dataclass(frozen=True)
class BeadsSpec:
    """``[beads]``: the beads (steel 440C of the paper by default)."""

    diameter_mm: float
    material: Material = STEEL_440C
    p: float = paper.P_MASS_RATIO


@dataclass(frozen=True)
class ContactsSpec:
    """``[contacts]``: static forces and the bead–magnet shear model."""

    F0_N: float
    F_N: float
    shear_model: str = "hertz"
    lambda_um: float = 3.0
    Kt_S_N_per_m: float | None = None


@dataclass(frozen=True)
class MagnetEntry:
    """One ``[[magnets]]`` table: a magnet geometry and its support."""

    name: str
    diameter_mm: float
    height_mm: float
    material: Material = NDFEB
    support: str = "clamped"
    glue_thickness_um: float = 100.0
    paper_f_flex1_Hz: float | None = None
    #: The bead-magnet static force: a number [N], "magnetic" (one bead on this magnet, computed from B_r),
    #: "magnetic-array" (the chain on an array of these magnets: F of its middle bead and F0 of its middle
    #: contact, :func:`femgran.fem.magnetostatics.array_force`), or None ([contacts] F_N).
    F_N: float | str | None = None
    #: With F_N = "magnetic-array": neighbouring magnets "alternating" (antiparallel) or "equal".
    polarity: str = "alternating"
    #: With F_N = "magnetic-array": the beads of the chain whose middle forces are used.
    array_beads: int = 5
    #: Remanence [T] for the magnetic force.
    Br_T: float = 1.37
    #: In the hypotheses' D sweep: "calibrated" (H recalibrated to paper_f_flex1_Hz at each D) or "fixed".
    sweep_height: str = "fixed"


@dataclass(frozen=True)
class MeshSettings:
    """``[mesh]``: element order, resolution, modal cut-off and error-estimate settings."""

    order: int = 2
    resolution: str = "default"
    cutoff_factor: float = 2.5
    error_factor: float = 1.5
    backend: str = "auto"
    #: The solves of the searches over geometry (the hypotheses' D sweep, the joint test's (D, H) grid, the paper
    #: conventions' bare magnets and their bare variants' searches):
    #: "axisymmetric" (by harmonics on the section: 1.2-12x faster than the 3D meshes and 7-220x more accurate) or
    #: "3d".
    #: The scene's own magnets (their modes, shapes and error estimates) and the bead-top searches are 3D.
    search_method: str = "axisymmetric"


@dataclass(frozen=True)
class ChainSettings:
    """``[chain]``: finite chains (bead counts, drive axis, loss factor)."""

    beads: tuple = (5, 15)
    drive: str = "x"
    loss_factor: float = 0.01
    drive_kind: str = "force"


@dataclass(frozen=True)
class MapSettings:
    """``[map]``: the (D, H) grid of the hypothesis map and its mesh (``mesh_factor`` x default size)."""

    diameters_mm: tuple = (6.0, 8.0, 10.0, 12.0, 14.0)
    heights_mm: tuple = (4.0, 8.0, 15.0, 25.0, 35.0, 45.0, 60.0)
    mesh_factor: float = 2.0
    #: computed only when the scene has a [map] table (the hypothesis test's D sweep is the exact contour)
    enabled: bool = False


@dataclass(frozen=True)
class TableSettings:
    """``[table]``: the substrate-stiffness table (geometries default to the scene's magnets)."""

    forces_N: tuple | None = None
    shear_models: tuple = ("hertz", "rough")
    n_frequencies: int = 301
    diameters_mm: tuple | None = None
    heights_mm: tuple | None = None


@dataclass(frozen=True)
class Scene:
    """A parsed and validated scene."""

    study: StudySpec
    beads: BeadsSpec
    contacts: ContactsSpec
    magnets: tuple = ()
    mesh: MeshSettings = field(default_factory=MeshSettings)
    chain: ChainSettings = field(default_factory=ChainSettings)
    map: MapSettings = field(default_factory=MapSettings)
    table: TableSettings = field(default_factory=TableSettings)
    observed: tuple = ()
    hypotheses: HypothesesSettings = field(default_factory=HypothesesSettings)
    source: str = "<scene>"
    joint: JointSettings = field(default_factory=JointSettings)

    def wants(self, item: str) -> bool:
        """Whether ``item`` is among the things to compute."""
        return item in self.study.compute

    @property
    def uses_fem(self) -> bool:
        """Whether any requested item needs the finite-element magnets."""
        return any(self.wants(i) for i in FEM_ITEMS) or (
            bool(self.magnets) and (self.wants("complex-bands") or self.wants("chain-spectrum")))


# ----------------------------------------------------------------------------- parsing


_MATERIAL_KEYS = ("material", "E_GPa", "nu", "rho_kg_m3")
_TABLES = ("study", "beads", "contacts", "magnets", "mesh", "chain", "map", "table", "observed", "hypotheses", "joint")


def parse_scene(text: str, name: str = "scene", source: str = "<scene>", data_dirs=()) -> Scene:
    """Parse and validate a scene from TOML text.

    A data file the scene names (``[[observed]] file``) is read only from the scene's folder
    (the current folder for a scene given as text) or one of ``data_dirs``, after symbolic links
    are resolved: a scene cannot make femgran read ``/etc/passwd``.

    Raises
    ------
    SceneError
        For malformed TOML, an unknown table or key, a key without its unit, a wrong
        type, an impossible value or a missing table; the message names file, line and key.
    """
    data = _load(text, source)
    lines = _key_lines(text)
    for t in data:
        if t not in _TABLES:
            n = lines.get((t, 0))
            where = f"{source}:{n}" if n else source
            raise SceneError(f"{where}: unknown table [{t}]; a scene has {', '.join(_TABLES)}")

    def table(key, required=False, why="") -> _Reader:
        return _table_reader(source, lines, data, key, required, why)

    study = _study(table("study", True, ": it says what to compute"), name)
    beads = _beads(table("beads", True, ": the bead diameter and material"))
    contacts = _contacts(table("contacts", True, ": the static forces F0_N and F_N"))
    magnets = _magnets(data.get("magnets", []), source, lines)
    mesh = _mesh(table("mesh"))
    chain = _chain(table("chain"), study)
    mp = _map(table("map"), study, "map" in data)
    tb = _table(table("table"), contacts)
    _check_magnets_given(source, study, magnets, tb)
    _check_search_method(source, study, magnets, mesh)
    observed = parse_observed(data.get("observed", []), source, lines, data_dirs=data_dirs)
    hyp = parse_hypotheses(table("hypotheses"))
    joint = parse_joint(table("joint"), "joint" in data)
    _check_observed(source, study, magnets, observed)
    return Scene(study=study, beads=beads, contacts=contacts, magnets=magnets, mesh=mesh, chain=chain,
                 map=mp, table=tb, observed=observed, hypotheses=hyp, source=source, joint=joint)


def _study(r: _Reader, name: str) -> StudySpec:
    """``[study]``; the hypothesis needs the sagittal plane."""
    compute = r.strings("compute", required=True, choices=COMPUTE_ITEMS)
    planes = r.strings("planes", PLANES, choices=PLANES)
    f_range = r.numbers("f_range_Hz", (100.0, 15000.0), lo=0, length=2)
    if not f_range[0] < f_range[1]:
        r.fail("f_range_Hz", f"needs LO < HI, got {list(f_range)}")
    if f_range[1] > MAX_FREQUENCY_HZ:
        r.fail("f_range_Hz", f"HI must be <= {MAX_FREQUENCY_HZ:g} Hz (quasi-static contacts: the shear wavelength "
                             f"in steel is 3 um there), got {f_range[1]:g}")
    study = StudySpec(
        compute=compute, name=r.string("name", name), title=r.string("title", ""),
        planes=tuple(p for p in PLANES if p in planes), f_range_Hz=f_range,
        n_frequencies=r.number("n_frequencies", 1500, lo=2, lo_open=False, hi=MAX_FREQUENCIES, hi_open=False,
                               integer=True),
        nk=r.number("nk", 201, lo=3, lo_open=False, hi=100_000, hi_open=False, integer=True),
        measured_gap_edge_Hz=r.number("measured_gap_edge_Hz", paper.MEASURED_GAP_EDGE_HZ, lo=0),
        verdict_tolerance=r.number("verdict_tolerance", 0.05, lo=0, hi=1),
    )
    if "hypothesis" in compute and "sagittal" not in study.planes:
        r.fail("planes", "the hypothesis tests the sagittal gap edge: include 'sagittal'")
    r.finish(_known(StudySpec))
    return study


def _beads(r: _Reader) -> BeadsSpec:
    """``[beads]``."""
    beads = BeadsSpec(diameter_mm=r.number("diameter_mm", required=True, lo=0), material=r.material(STEEL_440C),
                      p=r.number("p", paper.P_MASS_RATIO, lo=0))
    lo, hi = BEAD_DIAMETER_RANGE_MM
    if not lo <= beads.diameter_mm <= hi:
        r.fail("diameter_mm", f"must be in [{lo:g}, {hi:g}] mm (1 um to 1 m), got {beads.diameter_mm!r}")
    lo, hi = P_RANGE
    if not lo <= beads.p <= hi:
        r.fail("p", f"must be in [{lo:g}, {hi:g}] {P_REASON}, got {beads.p!r}")
    r.finish(_known(BeadsSpec, _MATERIAL_KEYS))
    return beads


def _contacts(r: _Reader) -> ContactsSpec:
    """``[contacts]``; the 'value' shear model needs Kt_S_N_per_m."""
    shear = r.string("shear_model", "hertz", choices=("hertz", "rough", "value"))
    contacts = ContactsSpec(F0_N=r.number("F0_N", required=True, lo=0), F_N=r.number("F_N", required=True, lo=0),
                            shear_model=shear, lambda_um=r.number("lambda_um", 3.0, lo=0),
                            Kt_S_N_per_m=r.number("Kt_S_N_per_m", None, lo=0, lo_open=False))
    if shear == "value" and contacts.Kt_S_N_per_m is None:
        r.fail("shear_model", "'value' needs Kt_S_N_per_m")
    r.finish(_known(ContactsSpec))
    return contacts


def _force(r: _Reader):
    """``F_N``: a force > 0 [N], "magnetic" (the magnet's own pull on one bead) or "magnetic-array" (F and
    F0 of the chain on an array of these magnets)."""
    if isinstance(r.data.get("F_N"), str):
        return r.string("F_N", choices=("magnetic", "magnetic-array"))
    return r.number("F_N", None, lo=0)


def _magnets(raw, source: str, lines: dict) -> tuple:
    """``[[magnets]]``: each entry, with names usable as file names and distinct."""
    if isinstance(raw, dict):
        raise SceneError(f"{source}: magnets must be an array of tables: write [[magnets]] for each magnet")
    if len(raw) > MAX_SCENE_MAGNETS:
        raise SceneError(f"{source}: at most {MAX_SCENE_MAGNETS} [[magnets]] (each is one or more FEM solves), "
                         f"got {len(raw)}")
    magnets = []
    for i, m in enumerate(raw):
        r = _Reader(source, lines, "magnets", i, m)
        mag = MagnetEntry(
            name=r.string("name", required=True), diameter_mm=r.number("diameter_mm", required=True, lo=0),
            height_mm=r.number("height_mm", required=True, lo=0), material=r.material(NDFEB),
            support=r.string("support", "clamped", choices=("clamped", "glue")),
            glue_thickness_um=r.number("glue_thickness_um", 100.0, lo=0),
            paper_f_flex1_Hz=r.number("paper_f_flex1_Hz", None, lo=0),
            F_N=_force(r), Br_T=r.number("Br_T", 1.37, lo=0, hi=10),
            sweep_height=r.string("sweep_height", "fixed", choices=("fixed", "calibrated")),
            polarity=r.string("polarity", "alternating", choices=("alternating", "equal")),
            array_beads=r.number("array_beads", 5, lo=1, lo_open=False, hi=41, hi_open=False, integer=True))
        if mag.F_N != "magnetic-array" and ("polarity" in m or "array_beads" in m):
            r.fail("polarity" if "polarity" in m else "array_beads", "only with F_N = \"magnetic-array\"")
        lo, hi = ASPECT_RANGE
        if not lo <= mag.height_mm / mag.diameter_mm <= hi:
            r.fail("height_mm", f"{mag.height_mm:g} mm is {mag.height_mm / mag.diameter_mm:.3g} x diameter_mm "
                                f"{mag.diameter_mm:g}: magnets are meshed for H/D in [{lo:g}, {hi:g}]")
        if mag.sweep_height == "calibrated" and mag.paper_f_flex1_Hz is None:
            r.fail("sweep_height", "'calibrated' needs paper_f_flex1_Hz (the frequency to calibrate to)")
        if not re.fullmatch(r"[A-Za-z0-9_\-]{1,64}", mag.name):
            r.fail("name", f"must be 1 to 64 letters, digits, '_' or '-' (it names files), got {mag.name!r}")
        if any(x.name == mag.name for x in magnets):
            r.fail("name", f"two magnets are called {mag.name!r}")
        r.finish(_known(MagnetEntry, _MATERIAL_KEYS))
        magnets.append(mag)
    return tuple(magnets)


def _mesh(r: _Reader) -> MeshSettings:
    """``[mesh]``."""
    mesh = MeshSettings(order=r.number("order", 2, integer=True, lo=1, hi=2, lo_open=False, hi_open=False),
                        resolution=r.string("resolution", "default", choices=("default", "fine")),
                        cutoff_factor=r.number("cutoff_factor", 2.5, lo=1, hi=20, hi_open=False),
                        error_factor=r.number("error_factor", 1.5, lo=1),
                        backend=r.string("backend", "auto", choices=("auto", "pardiso", "cholmod", "superlu")),
                        search_method=r.string("search_method", "axisymmetric", choices=("axisymmetric", "3d")))
    r.finish(_known(MeshSettings))
    return mesh


#: The longest chain a scene may ask for (15 beads take milliseconds a frequency; 200 take seconds).
MAX_BEADS = 200


def _chain(r: _Reader, study: StudySpec) -> ChainSettings:
    """``[chain]``; a chain spectrum needs the plane its drive excites among the study's planes."""
    chain = ChainSettings(beads=r.numbers("beads", (5, 15), integer=True, lo=1, lo_open=False),
                          drive=r.string("drive", "x", choices=("x", "y", "z")),
                          loss_factor=r.number("loss_factor", 0.01, lo=0, lo_open=False),
                          drive_kind=r.string("drive_kind", "force", choices=("force", "displacement")))
    drive_plane = "horizontal" if chain.drive == "z" else "sagittal"
    if chain.loss_factor > LOSS_FACTOR_MAX:
        r.fail("loss_factor", f"must be in [0, {LOSS_FACTOR_MAX:g}] {LOSS_FACTOR_REASON}, got {chain.loss_factor!r}")
    if max(chain.beads) > MAX_BEADS:  # a dense solve of 6 N unknowns per frequency
        r.fail("beads", f"at most {MAX_BEADS} beads (a dense solve per frequency), got {max(chain.beads)}")
    if "chain-spectrum" in study.compute and drive_plane not in study.planes:
        r.fail("drive", f"drive {chain.drive!r} excites the {drive_plane} plane, which [study] planes leaves out")
    r.finish(_known(ChainSettings))
    return chain


def _map(r: _Reader, study: StudySpec, given: bool) -> MapSettings:
    """``[map]`` (computed with the hypothesis when the table is given); at least 2 diameters and 2 heights."""
    mp = MapSettings(diameters_mm=r.numbers("diameters_mm", MapSettings.diameters_mm, lo=0),
                     heights_mm=r.numbers("heights_mm", MapSettings.heights_mm, lo=0),
                     mesh_factor=r.number("mesh_factor", 2.0, lo=1, lo_open=False), enabled=given)
    lo, hi = ASPECT_RANGE
    for D in mp.diameters_mm:
        for H in mp.heights_mm:
            if not lo <= H / D <= hi:
                r.fail("heights_mm", f"{H:g} mm is {H / D:.3g} x diameters_mm {D:g}: magnets are meshed for "
                                     f"H/D in [{lo:g}, {hi:g}]")
    if "hypothesis" in study.compute and (len(mp.diameters_mm) < 2 or len(mp.heights_mm) < 2):
        r.fail("diameters_mm" if len(mp.diameters_mm) < 2 else "heights_mm", "the map needs at least 2 values")
    r.finish(tuple(k for k in _known(MapSettings) if k != "enabled"))
    return mp


def _table(r: _Reader, contacts: ContactsSpec) -> TableSettings:
    """``[table]``; 'value' needs [contacts] Kt_S_N_per_m; geometries come as both lists or neither."""
    tb = TableSettings(forces_N=r.numbers("forces_N", None, lo=0),
                       shear_models=r.strings("shear_models", ("hertz", "rough"), choices=("hertz", "rough", "value")),
                       n_frequencies=r.number("n_frequencies", 301, lo=1, lo_open=False, hi=MAX_FREQUENCIES, hi_open=False,
                                              integer=True),
                       diameters_mm=r.numbers("diameters_mm", None, lo=0),
                       heights_mm=r.numbers("heights_mm", None, lo=0))
    if "value" in tb.shear_models and contacts.Kt_S_N_per_m is None:
        r.fail("shear_models", "'value' needs [contacts] Kt_S_N_per_m")
    if (tb.diameters_mm is None) != (tb.heights_mm is None):
        r.fail("diameters_mm" if tb.heights_mm is not None else "heights_mm",
               "give both diameters_mm and heights_mm, or neither (then the scene's magnets)")
    lo, hi = ASPECT_RANGE
    for D in tb.diameters_mm or ():
        for H in tb.heights_mm or ():
            if not lo <= H / D <= hi:
                r.fail("heights_mm", f"{H:g} mm is {H / D:.3g} x diameters_mm {D:g}: magnets are meshed for "
                                     f"H/D in [{lo:g}, {hi:g}]")
    r.finish(_known(TableSettings))
    return tb


def _check_magnets_given(source: str, study: StudySpec, magnets: tuple, tb: TableSettings) -> None:
    """The FEM items need at least one magnet (a substrate table with its own geometries does not)."""
    fem_items = [i for i in study.compute if i in FEM_ITEMS]
    needs_magnets = [i for i in fem_items if not (i == "substrate-table" and tb.diameters_mm is not None)]
    if needs_magnets and not magnets:
        raise SceneError(f"{source}: missing table [[magnets]]: {', '.join(needs_magnets)} "
                         "need at least one magnet")


def _check_search_method(source: str, study: StudySpec, magnets: tuple, mesh: MeshSettings) -> None:
    """The section solves of ``search_method = "axisymmetric"`` refuse a nearly incompressible magnet: say it here,
    with the scene's remedy, not from a worker once the run has started."""
    from ..fem.axisymmetric import MIN_COMPRESSIBILITY

    if mesh.search_method != "axisymmetric" or "hypothesis" not in study.compute:  # no search is solved
        return
    for m in magnets:
        if 1 - 2 * m.material.nu < MIN_COMPRESSIBILITY:
            raise SceneError(f"{source}: magnet {m.name!r}: Poisson's ratio {m.material.nu!r} is within "
                             f"{MIN_COMPRESSIBILITY / 2:g} of 0.5, which the axisymmetric section (displacements "
                             'only) does not solve: set [mesh] search_method = "3d"')


def _check_observed(source: str, study: StudySpec, magnets: tuple, observed: tuple) -> None:
    """The hypothesis test needs every observable's magnet among the scene's, and one lower edge to fit."""
    if "hypothesis" not in study.compute:
        return
    names = {m.name for m in magnets}
    for o in observed:
        if o.magnet not in names:
            raise SceneError(f"{source}: observable {o.name!r} is on magnet {o.magnet!r}, which [[magnets]] "
                             f"does not have (it has {', '.join(sorted(names)) or 'none'})")
    if not any(o.kind in ("gap_edge", "spectrum") for o in observed):
        raise SceneError(f"{source}: the hypotheses are fitted to a lower gap edge: [[observed]] needs one "
                         "entry with kind = \"gap_edge\" (or a measured \"spectrum\", whose first resonance is one)")


def load_scene(path: str | Path, *, data_dirs=()) -> Scene:
    """Read and validate a scene file (see :func:`parse_scene`).

    The file must be a regular file of at most :data:`femgran._io.USER_TEXT_MAX_BYTES` (a FIFO or
    a device is refused before it is opened). Its data files (a measured spectrum) must lie in the
    scene's folder or one of ``data_dirs`` (``femgran run --data-dir``).
    """
    path = Path(path)
    try:
        text = read_user_text(path, "scene")
    except ValueError as exc:
        raise SceneError(str(exc)) from None
    return parse_scene(text, name=path.stem, source=str(path), data_dirs=data_dirs)


def scenes_dir() -> Path:
    """The folder of the scenes shipped with femgran (``paper.toml`` and examples)."""
    return Path(__file__).parent / "scenes"


def default_scene_path() -> Path:
    """The paper's study, ``paper.toml``."""
    return scenes_dir() / "paper.toml"


def short_height_mm(scene: Scene) -> float:
    """The 4 mm magnets' height [mm]: the scene magnet named ``short`` (else the second), else 4 mm."""
    short = [m for m in scene.magnets if m.name == "short"] or list(scene.magnets[1:2])
    return short[0].height_mm if short else 4.0
