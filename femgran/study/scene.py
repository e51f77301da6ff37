"""Scenes: one study described in a TOML file, parsed into frozen dataclasses and validated.

A scene has the tables ``[study]`` (what to compute, planes, frequency range),
``[beads]``, ``[contacts]``, ``[[magnets]]`` (one table per magnet geometry; needed
when something is computed on the FEM magnets) and the optional ``[mesh]``,
``[chain]``, ``[map]`` and ``[table]``. Every key carries its unit in its name
(``height_mm``, ``F_N``, ``f_range_Hz``). An unknown key, a key without its unit,
a wrong type, an impossible value or a missing table raises :class:`SceneError`
with the file, the line and the key. ``scenes/paper.toml`` is the paper's study.

This module imports only the standard library and femgran's materials: reading a
scene never imports the finite-element stack.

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

import math
import re
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from .. import paper
from ..materials import NDFEB, STEEL_440C, Material

__all__ = [
    "SceneError", "Scene", "StudySpec", "BeadsSpec", "ContactsSpec", "MagnetEntry", "MeshSettings",
    "ChainSettings", "MapSettings", "TableSettings", "COMPUTE_ITEMS", "FEM_ITEMS", "load_scene",
    "parse_scene", "default_scene_path", "scenes_dir",
]

#: What a scene can ask for.
COMPUTE_ITEMS = ("stiffness", "magnet-modes", "compliance", "substrate-table", "dispersion",
                 "coupled-dispersion", "complex-bands", "chain-spectrum", "hypothesis")
#: Items that need the FEM magnets ([[magnets]]); complex bands and chain spectra use them when given.
FEM_ITEMS = ("magnet-modes", "compliance", "substrate-table", "coupled-dispersion", "hypothesis")
PLANES = ("sagittal", "horizontal")


class SceneError(ValueError):
    """A malformed scene; the message names the file, line and key."""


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


@dataclass(frozen=True)
class MeshSettings:
    """``[mesh]``: element order, resolution, modal cut-off and error-estimate settings."""

    order: int = 2
    resolution: str = "default"
    cutoff_factor: float = 2.5
    error_factor: float = 1.5
    backend: str = "auto"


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
    source: str = "<scene>"

    def wants(self, item: str) -> bool:
        """Whether ``item`` is among the things to compute."""
        return item in self.study.compute

    @property
    def uses_fem(self) -> bool:
        """Whether any requested item needs the finite-element magnets."""
        return any(self.wants(i) for i in FEM_ITEMS) or (
            bool(self.magnets) and (self.wants("complex-bands") or self.wants("chain-spectrum")))


# ----------------------------------------------------------------------------- locating keys


_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\"' ]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\-]+|\"[^\"]*\")\s*=")


def _key_lines(text: str) -> dict:
    """{(table, index, key): line} and {(table, index): header line} of a TOML text.

    ``index`` counts ``[[table]]`` entries (0 for plain tables); enough for scenes,
    which use no dotted keys or multi-line inline tables.
    """
    lines: dict = {}
    table, index = "", 0
    counts: dict = {}
    for n, raw in enumerate(text.splitlines(), start=1):
        m = _HEADER.match(raw)
        if m:
            table = m.group(2).strip().strip("\"'")
            if m.group(1) == "[[":
                index = counts.get(table, -1) + 1
                counts[table] = index
            else:
                index = 0
            lines.setdefault((table, index), n)
            continue
        m = _KEY.match(raw)
        if m:
            lines.setdefault((table, index, m.group(1).strip('"')), n)
    return lines


class _Reader:
    """Typed access to one table with errors naming file, line and key."""

    def __init__(self, source: str, lines: dict, table: str, index: int | None, data: dict):
        self.source, self.lines, self.table, self.index = source, lines, table, index
        self.data = data
        self.used: set = set()

    def label(self, key: str | None = None) -> str:
        t = self.table if self.index is None else f"{self.table}[{self.index}]"
        return t if key is None else f"{t}.{key}"

    def where(self, key: str | None = None) -> str:
        i = self.index or 0
        n = self.lines.get((self.table, i, key)) if key is not None else None
        n = n or self.lines.get((self.table, i))
        return f"{self.source}:{n}" if n else self.source

    def fail(self, key: str | None, message: str):
        what = f"key '{self.label(key)}'" if key is not None else f"table [{self.label()}]"
        raise SceneError(f"{self.where(key)}: {what}: {message}")

    def _get(self, key, default, required):
        self.used.add(key)
        if key not in self.data:
            stem = key.split("_")[0]
            if stem != key and stem in self.data and stem not in self.used:
                self.fail(stem, f"has no unit: write {key!r}")
            if required:
                self.fail(None, f"missing required key '{key}'")
            return default, False
        return self.data[key], True

    def number(self, key, default=None, *, required=False, lo=None, hi=None, lo_open=True, hi_open=True,
               integer=False):
        v, given = self._get(key, default, required)
        if not given:
            return v
        kind = "an integer" if integer else "a number"
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
            self.fail(key, f"must be {kind}, got {type(v).__name__} {v!r}")
        if not math.isfinite(v):
            self.fail(key, f"must be finite, got {v!r}")
        self._range(key, v, lo, hi, lo_open, hi_open)
        return int(v) if integer else float(v)

    def _range(self, key, v, lo, hi, lo_open, hi_open):
        if lo is not None and (v <= lo if lo_open else v < lo):
            self.fail(key, f"must be {'>' if lo_open else '>='} {lo:g}, got {v!r}")
        if hi is not None and (v >= hi if hi_open else v > hi):
            self.fail(key, f"must be {'<' if hi_open else '<='} {hi:g}, got {v!r}")

    def string(self, key, default=None, *, required=False, choices=None):
        v, given = self._get(key, default, required)
        if not given:
            return v
        if not isinstance(v, str):
            self.fail(key, f"must be a string, got {type(v).__name__} {v!r}")
        if choices is not None and v not in choices:
            self.fail(key, f"must be one of {', '.join(choices)}; got {v!r}")
        return v

    def numbers(self, key, default=None, *, required=False, lo=None, lo_open=True, integer=False, length=None):
        v, given = self._get(key, default, required)
        if not given:
            return v
        kind = "integers" if integer else "numbers"
        if not isinstance(v, list):
            self.fail(key, f"must be a list of {kind}, got {type(v).__name__} {v!r}")
        if not v:
            self.fail(key, "must not be empty")
        if length is not None and len(v) != length:
            self.fail(key, f"must have {length} values, got {len(v)}")
        out = []
        for x in v:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or (integer and not isinstance(x, int)):
                self.fail(key, f"must be a list of {kind}, got {type(x).__name__} {x!r} in it")
            if not math.isfinite(x):
                self.fail(key, f"values must be finite, got {x!r}")
            self._range(key, x, lo, None, lo_open, True)
            out.append(int(x) if integer else float(x))
        return tuple(out)

    def strings(self, key, default=None, *, required=False, choices=None):
        v, given = self._get(key, default, required)
        if not given:
            return v
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            self.fail(key, f"must be a list of strings, got {v!r}")
        if not v:
            self.fail(key, "must not be empty")
        for x in v:
            if choices is not None and x not in choices:
                self.fail(key, f"unknown value {x!r}; choose from {', '.join(choices)}")
        if len(set(v)) != len(v):
            self.fail(key, f"has repeated values: {v!r}")
        return tuple(v)

    def material(self, default: Material) -> Material:
        name = self.string("material", None)
        mat = default
        if name is not None:
            presets = {m.name.lower(): m for m in (STEEL_440C, NDFEB)}
            if name.lower() not in presets:
                self.fail("material", f"unknown material {name!r}; choose from {', '.join(presets)} "
                                      "(or give E_GPa, nu, rho_kg_m3)")
            mat = presets[name.lower()]
        E = self.number("E_GPa", None, lo=0)
        nu = self.number("nu", None, lo=-1, hi=0.5)
        rho = self.number("rho_kg_m3", None, lo=0)
        changes = {k: v for k, v in (("E", None if E is None else E * 1e9), ("nu", nu), ("rho", rho))
                   if v is not None}
        return mat.replace(**changes) if changes else mat

    def finish(self, known: tuple) -> None:
        """Reject keys that were not read: unknown ones, and those missing their unit."""
        for key in self.data:
            if key in self.used:
                continue
            unit = [k for k in known if k.startswith(key + "_")]
            if unit:
                self.fail(key, f"has no unit: write {' or '.join(repr(u) for u in unit)}")
            close = [k for k in known if k.lower() == key.lower()]
            hint = f" (did you mean {close[0]!r}?)" if close else f"; known keys: {', '.join(known)}"
            self.fail(key, f"unknown key{hint}")


def _known(cls, extra=()) -> tuple:
    names = [f.name for f in fields(cls)] + list(extra)
    return tuple(dict.fromkeys(names))


# ----------------------------------------------------------------------------- parsing


_MATERIAL_KEYS = ("material", "E_GPa", "nu", "rho_kg_m3")
_TABLES = ("study", "beads", "contacts", "magnets", "mesh", "chain", "map", "table")


def parse_scene(text: str, name: str = "scene", source: str = "<scene>") -> Scene:
    """Parse and validate a scene from TOML text.

    Raises
    ------
    SceneError
        For malformed TOML, an unknown table or key, a key without its unit, a wrong
        type, an impossible value or a missing table; the message names file, line and key.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{source}: not valid TOML: {exc}") from None
    lines = _key_lines(text)
    for t in data:
        if t not in _TABLES:
            n = lines.get((t, 0))
            where = f"{source}:{n}" if n else source
            raise SceneError(f"{where}: unknown table [{t}]; a scene has {', '.join(_TABLES)}")

    def table(key, required=False, why="") -> _Reader:
        v = data.get(key)
        if v is None:
            if required:
                raise SceneError(f"{source}: missing table [{key}]{why}")
            v = {}
        if not isinstance(v, dict):
            raise SceneError(f"{source}: [{key}] must be a table (write [{key}]), got {type(v).__name__}")
        return _Reader(source, lines, key, None, v)

    r = table("study", True, ": it says what to compute")
    compute = r.strings("compute", required=True, choices=COMPUTE_ITEMS)
    planes = r.strings("planes", PLANES, choices=PLANES)
    f_range = r.numbers("f_range_Hz", (100.0, 15000.0), lo=0, length=2)
    if not f_range[0] < f_range[1]:
        r.fail("f_range_Hz", f"needs LO < HI, got {list(f_range)}")
    study = StudySpec(
        compute=compute, name=r.string("name", name), title=r.string("title", ""),
        planes=tuple(p for p in PLANES if p in planes), f_range_Hz=f_range,
        n_frequencies=r.number("n_frequencies", 1500, lo=2, lo_open=False, integer=True),
        nk=r.number("nk", 201, lo=3, lo_open=False, integer=True),
        measured_gap_edge_Hz=r.number("measured_gap_edge_Hz", paper.MEASURED_GAP_EDGE_HZ, lo=0),
        verdict_tolerance=r.number("verdict_tolerance", 0.05, lo=0, hi=1),
    )
    if "hypothesis" in compute and "sagittal" not in study.planes:
        r.fail("planes", "the hypothesis tests the sagittal gap edge: include 'sagittal'")
    r.finish(_known(StudySpec))

    r = table("beads", True, ": the bead diameter and material")
    beads = BeadsSpec(diameter_mm=r.number("diameter_mm", required=True, lo=0), material=r.material(STEEL_440C),
                      p=r.number("p", paper.P_MASS_RATIO, lo=0))
    r.finish(_known(BeadsSpec, _MATERIAL_KEYS))

    r = table("contacts", True, ": the static forces F0_N and F_N")
    shear = r.string("shear_model", "hertz", choices=("hertz", "rough", "value"))
    contacts = ContactsSpec(F0_N=r.number("F0_N", required=True, lo=0), F_N=r.number("F_N", required=True, lo=0),
                            shear_model=shear, lambda_um=r.number("lambda_um", 3.0, lo=0),
                            Kt_S_N_per_m=r.number("Kt_S_N_per_m", None, lo=0, lo_open=False))
    if shear == "value" and contacts.Kt_S_N_per_m is None:
        r.fail("shear_model", "'value' needs Kt_S_N_per_m")
    r.finish(_known(ContactsSpec))

    raw = data.get("magnets", [])
    if isinstance(raw, dict):
        raise SceneError(f"{source}: magnets must be an array of tables: write [[magnets]] for each magnet")
    magnets = []
    for i, m in enumerate(raw):
        r = _Reader(source, lines, "magnets", i, m)
        mag = MagnetEntry(
            name=r.string("name", required=True), diameter_mm=r.number("diameter_mm", required=True, lo=0),
            height_mm=r.number("height_mm", required=True, lo=0), material=r.material(NDFEB),
            support=r.string("support", "clamped", choices=("clamped", "glue")),
            glue_thickness_um=r.number("glue_thickness_um", 100.0, lo=0),
            paper_f_flex1_Hz=r.number("paper_f_flex1_Hz", None, lo=0))
        if not re.fullmatch(r"[A-Za-z0-9_\-]+", mag.name):
            r.fail("name", f"must be letters, digits, '_' or '-' (it names files), got {mag.name!r}")
        if any(x.name == mag.name for x in magnets):
            r.fail("name", f"two magnets are called {mag.name!r}")
        r.finish(_known(MagnetEntry, _MATERIAL_KEYS))
        magnets.append(mag)
    fem_items = [i for i in compute if i in FEM_ITEMS]

    r = table("mesh")
    mesh = MeshSettings(order=r.number("order", 2, integer=True, lo=1, hi=2, lo_open=False, hi_open=False),
                        resolution=r.string("resolution", "default", choices=("default", "fine")),
                        cutoff_factor=r.number("cutoff_factor", 2.5, lo=1),
                        error_factor=r.number("error_factor", 1.5, lo=1),
                        backend=r.string("backend", "auto", choices=("auto", "pardiso", "cholmod", "superlu")))
    r.finish(_known(MeshSettings))

    r = table("chain")
    chain = ChainSettings(beads=r.numbers("beads", (5, 15), integer=True, lo=1, lo_open=False),
                          drive=r.string("drive", "x", choices=("x", "y", "z")),
                          loss_factor=r.number("loss_factor", 0.01, lo=0, lo_open=False),
                          drive_kind=r.string("drive_kind", "force", choices=("force", "displacement")))
    drive_plane = "horizontal" if chain.drive == "z" else "sagittal"
    if "chain-spectrum" in compute and drive_plane not in study.planes:
        r.fail("drive", f"drive {chain.drive!r} excites the {drive_plane} plane, which [study] planes leaves out")
    r.finish(_known(ChainSettings))

    r = table("map")
    mp = MapSettings(diameters_mm=r.numbers("diameters_mm", MapSettings.diameters_mm, lo=0),
                     heights_mm=r.numbers("heights_mm", MapSettings.heights_mm, lo=0),
                     mesh_factor=r.number("mesh_factor", 2.0, lo=1, lo_open=False))
    if "hypothesis" in compute and (len(mp.diameters_mm) < 2 or len(mp.heights_mm) < 2):
        r.fail("diameters_mm" if len(mp.diameters_mm) < 2 else "heights_mm", "the map needs at least 2 values")
    r.finish(_known(MapSettings))

    r = table("table")
    tb = TableSettings(forces_N=r.numbers("forces_N", None, lo=0),
                       shear_models=r.strings("shear_models", ("hertz", "rough"), choices=("hertz", "rough", "value")),
                       n_frequencies=r.number("n_frequencies", 301, lo=1, lo_open=False, integer=True),
                       diameters_mm=r.numbers("diameters_mm", None, lo=0),
                       heights_mm=r.numbers("heights_mm", None, lo=0))
    if "value" in tb.shear_models and contacts.Kt_S_N_per_m is None:
        r.fail("shear_models", "'value' needs [contacts] Kt_S_N_per_m")
    if (tb.diameters_mm is None) != (tb.heights_mm is None):
        r.fail("diameters_mm" if tb.heights_mm is not None else "heights_mm",
               "give both diameters_mm and heights_mm, or neither (then the scene's magnets)")
    r.finish(_known(TableSettings))

    needs_magnets = [i for i in fem_items if not (i == "substrate-table" and tb.diameters_mm is not None)]
    if needs_magnets and not magnets:
        raise SceneError(f"{source}: missing table [[magnets]]: {', '.join(needs_magnets)} "
                         "need at least one magnet")
    return Scene(study=study, beads=beads, contacts=contacts, magnets=tuple(magnets), mesh=mesh, chain=chain,
                 map=mp, table=tb, source=source)


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file (see :func:`parse_scene`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(f"scene file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"cannot read scene {path}: {exc}") from None
    return parse_scene(text, name=path.stem, source=str(path))


def scenes_dir() -> Path:
    """The folder of the scenes shipped with femgran (``paper.toml`` and examples)."""
    return Path(__file__).parent / "scenes"


def default_scene_path() -> Path:
    """The paper's study, ``paper.toml``."""
    return scenes_dir() / "paper.toml"
