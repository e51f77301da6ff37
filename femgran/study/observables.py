"""What was measured, and how the competing explanations are swept: ``[[observed]]`` and ``[hypotheses]``.

An :class:`Observable` is one measured feature with its tolerance and where it was
read (which magnet's chain, how many beads, drive axis and velocity component):

- ``gap_edge``: the top of the sagittal gap from 0 Hz, ``value_Hz``; read on the
  chains of ``beads`` (the first resonance of the spectrum, :mod:`femgran.lattice.features`);
- ``dip``: a narrow dip near ``value_Hz`` (the ZGV point of the lattice), read on each chain of ``beads``;
- ``gap_count``: ``count`` sagittal gaps below the scene's top frequency, optionally
  with their ``bounds_Hz`` (flat list lo1, hi1, lo2, hi2, ...), judged on the infinite lattice;
- ``weaker_than_hertz``: the magnet's edge lies below the Hertzian rigid-magnet edge
  by more than the tolerance (qualitative; the lattice's k = 0 edge);
- ``spectrum``: a measured spectrum (``file``: a CSV of frequency [Hz] and amplitude, any
  units, read at scene load), on the chain of ``beads``: its first resonance and its gaps,
  read by the extractor, are compared with the same features of the predicted spectrum
  of that chain on the same frequencies.

The paper's four are the default (:data:`PAPER_OBSERVABLES`). This module imports
only the standard library and the scene reader.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .. import paper
from .._io import _shown, read_user_text
from .conventions import SHORT_MESH_FACTOR
from ._toml import SceneError, _known, _Reader

__all__ = ["CONVENTIONS", "OBSERVABLE_KINDS", "Observable", "PAPER_OBSERVABLES", "HypothesesSettings", "parse_observed",
           "parse_hypotheses", "DEFAULT_TOLERANCE"]

#: The kinds of measured feature a scene can state.
OBSERVABLE_KINDS = ("gap_edge", "dip", "gap_count", "weaker_than_hertz", "spectrum")
#: The conventions of the paper's FEM searched (femgran.study.conventions.VARIANTS; a test checks they agree).
CONVENTIONS = ("clamped", "glue", "bead-bonded", "bead-mass")
#: Relative tolerance of an observable that does not give its own (the issue's 3 %).
DEFAULT_TOLERANCE = 0.03


@dataclass(frozen=True)
class Observable:
    """One measured feature (see the module docstring); frequencies in Hz."""

    name: str
    kind: str
    value_Hz: float | None = None
    count: int | None = None
    bounds_Hz: tuple = ()
    tolerance: float = DEFAULT_TOLERANCE
    magnet: str = "tall"
    beads: tuple = ()
    drive: str = "x"
    velocity: str = "x"
    file: str = ""
    spectrum: tuple = ()  # ((f_Hz, ...), (amplitude, ...)) of a ``spectrum`` observable

    @property
    def measured(self):
        """The measured value: a frequency, a gap count, or True (a qualitative feature)."""
        if self.kind in ("gap_edge", "dip"):
            return self.value_Hz
        if self.kind == "gap_count":
            return self.count
        return True

    def describe(self) -> str:
        """One line: what was measured and where."""
        where = (f"{'/'.join(str(n) for n in self.beads)}-bead chain, {self.drive} drive, "
                 f"{self.velocity} velocity" if self.beads else "infinite lattice")
        if self.kind == "spectrum":
            what = f"measured spectrum {self.file} ({len(self.spectrum[0])} frequencies)"
        elif self.kind == "gap_edge":
            what = f"lower sagittal gap edge {self.value_Hz:g} Hz"
        elif self.kind == "dip":
            what = f"dip at {self.value_Hz:g} Hz"
        elif self.kind == "gap_count":
            what = f"{self.count} sagittal gaps" + (
                " at " + ", ".join(f"[{lo:g}, {hi:g}]" for lo, hi in self.bounds_Hz) + " Hz" if self.bounds_Hz else "")
        else:
            what = "K̃_S weaker than Hertz (edge below the Hertzian one)"
        return f"{what} on magnet {self.magnet} ({where}; tolerance {100 * self.tolerance:g} %)"


#: The paper's measured features (femgran.paper), the default of a scene without [[observed]].
PAPER_OBSERVABLES = (
    Observable("lower-edge", "gap_edge", value_Hz=paper.MEASURED_GAP_EDGE_HZ, magnet="tall",
               beads=(paper.EDGE_CHAIN_BEADS,)),
    Observable("dip", "dip", value_Hz=paper.DIP_HZ, magnet="tall", beads=paper.DIP_CHAIN_BEADS),
    Observable("three-gaps", "gap_count", count=paper.SAGITTAL_GAP_COUNT, bounds_Hz=paper.FITTED_MODEL_GAPS_HZ,
               magnet="tall"),
    Observable("short-weaker", "weaker_than_hertz", magnet="short"),
)


@dataclass(frozen=True)
class HypothesesSettings:
    """``[hypotheses]``: the free parameters' plausible ranges and the unknowns swept.

    Attributes
    ----------
    diameters_mm : tuple
        The magnet diameters of H1/H3 (each magnet with ``sweep_height = "calibrated"``
        recalibrated to its ``paper_f_flex1_Hz`` at each); its ends are D's plausible range.
    lambda_range_um : tuple
        Plausible range of the rough contact's elastic length (the paper's AFM: 2-3 µm).
    supports : tuple
        Magnet supports swept (``clamped``, ``glue``).
    drive_kinds : tuple
        Chain drives swept (``force``, ``displacement``): the paper does not say which.
    forces_N : tuple
        Extra bead–magnet forces swept besides each magnet's own.
    magnetic_force : bool
        Also sweep the force each magnet's field puts on its bead (magnetostatics).
    magnet_loss_factor : float
        Modal loss factor of the magnets in the chain spectra.
    short_mesh_factor : float
        Mesh of the fixed-height magnets of the D sweep, x default size.
    prominence_dB, depth_dB : float
        The feature extractor's thresholds (femgran.lattice.features).
    conventions : tuple
        What the paper's FEM may have modelled (:data:`CONVENTIONS`): for each, the (D, H)
        reproducing both its frequencies is searched and carried through H1.
    """

    diameters_mm: tuple = (6.0, 8.0, 10.0, 12.0, 14.0, 16.0)
    lambda_range_um: tuple = (1.0, 5.0)
    supports: tuple = ("clamped", "glue")
    drive_kinds: tuple = ("force", "displacement")
    forces_N: tuple = ()
    magnetic_force: bool = False
    magnet_loss_factor: float = 1e-3
    short_mesh_factor: float = SHORT_MESH_FACTOR
    prominence_dB: float = 3.0
    depth_dB: float = 20.0
    conventions: tuple = CONVENTIONS


def parse_observed(raw, source: str, lines: dict, data_dirs=()) -> tuple:
    """``[[observed]]`` entries (an empty list: the paper's)."""
    if isinstance(raw, dict):
        raise SceneError(f"{source}: observed must be an array of tables: write [[observed]] for each feature")
    if not raw:
        return PAPER_OBSERVABLES
    out = []
    for i, m in enumerate(raw):
        r = _Reader(source, lines, "observed", i, m)
        kind = r.string("kind", required=True, choices=OBSERVABLE_KINDS)
        needs_f = kind in ("gap_edge", "dip")
        value = r.number("value_Hz", None, required=needs_f, lo=0)
        count = r.number("count", None, required=kind == "gap_count", lo=1, lo_open=False, hi=100,
                         hi_open=False, integer=True)
        flat = r.numbers("bounds_Hz", (), lo=0, lo_open=False)
        if flat and (len(flat) != 2 * (count or 0) or any(a >= b for a, b in zip(flat[::2], flat[1::2]))):
            r.fail("bounds_Hz", f"needs lo1, hi1, ... with lo < hi for each of the {count} gaps, got {list(flat)}")
        needs_chain = needs_f or kind == "spectrum"
        beads = r.numbers("beads", (5,) if needs_chain else (), integer=True, lo=1, lo_open=False)
        if kind == "spectrum" and len(beads) != 1:
            r.fail("beads", f"a measured spectrum was read on one chain: give one bead count, got {list(beads)}")
        file = r.string("file", "", required=kind == "spectrum")
        spectrum = _read_spectrum(r, file, source, data_dirs) if kind == "spectrum" else ()
        if max(beads, default=0) > 200:
            r.fail("beads", f"at most 200 beads, got {max(beads)}")
        obs = Observable(
            name=r.string("name", required=True), kind=kind, value_Hz=value, count=count,
            bounds_Hz=tuple(zip(flat[::2], flat[1::2])), tolerance=r.number("tolerance", DEFAULT_TOLERANCE, lo=0,
                                                                             hi=1),
            magnet=r.string("magnet", "tall"), beads=beads if needs_chain else (),
            drive=r.string("drive", "x", choices=("x", "y")),
            velocity=r.string("velocity", "x", choices=("x", "y")), file=file, spectrum=spectrum)
        if any(o.name == obs.name for o in out):
            r.fail("name", f"two observables are called {obs.name!r}")
        r.finish(tuple(k for k in _known(Observable) if k != "spectrum"))
        out.append(obs)
    return tuple(out)


def _data_file(r: _Reader, file: str, source: str, data_dirs=()) -> Path:
    """The scene's data file ``file``, resolved inside the scene's folder or one of ``data_dirs``."""
    base = Path(source).parent if source not in ("<scene>", "") else Path.cwd()
    roots = [base, *map(Path, data_dirs)]
    path = Path(file) if Path(file).is_absolute() else base / file
    try:
        real = path.resolve(strict=True)
    except (OSError, RuntimeError):  # missing, a symlink loop, a name too long
        r.fail("file", f"no such file {_shown(file)} (looked in {_shown(base)})")
    for root in roots:
        try:
            if real.is_relative_to(root.resolve()):
                return real
        except (OSError, RuntimeError):
            continue
    r.fail("file", f"{_shown(file)} lies outside the scene's folder {_shown(base)}: a scene reads data only "
                   "from its own folder (or a folder given with femgran run --data-dir)")


def _read_spectrum(r: _Reader, file: str, source: str, data_dirs=()) -> tuple:
    """((f, ...), (amplitude, ...)) of a CSV beside the scene: two numeric columns, an optional header row.

    Error messages give the line number and what is wrong, never the line's content.
    """
    import csv
    import math

    path = _data_file(r, file, source, data_dirs)
    try:
        rows = list(csv.reader(read_user_text(path, "spectrum").splitlines()))
    except (ValueError, csv.Error) as exc:
        r.fail("file", str(exc))
    f, a = [], []
    for n, row in enumerate(rows, 1):
        if not row or row[0].lstrip().startswith("#"):
            continue
        try:
            x, y = float(row[0]), float(row[1])
        except (ValueError, IndexError):
            if not f and n == 1:  # a header
                continue
            r.fail("file", f"{_shown(file)}:{n}: needs two numbers (frequency in Hz, amplitude) in its first two "
                           f"columns ({len(row)} column{'s' if len(row) != 1 else ''} found)")
        if not (math.isfinite(x) and math.isfinite(y) and x > 0 and y >= 0):
            r.fail("file", f"{_shown(file)}:{n}: frequency must be > 0 and amplitude >= 0, both finite")
        f.append(x)
        a.append(y)
        if len(f) > 100_000:
            r.fail("file", f"{_shown(file)}: at most 100000 frequencies")
    if len(f) < 20 or any(b <= x for x, b in zip(f, f[1:])):
        r.fail("file", f"{_shown(file)}: needs at least 20 rows at increasing frequencies, got {len(f)}")
    return tuple(f), tuple(a)


def parse_hypotheses(r: _Reader) -> HypothesesSettings:
    """``[hypotheses]``."""
    D = r.numbers("diameters_mm", HypothesesSettings.diameters_mm, lo=0)
    if len(D) < 2 or list(D) != sorted(set(D)):
        r.fail("diameters_mm", f"needs at least 2 increasing diameters, got {list(D)}")
    if max(D) > 100:
        r.fail("diameters_mm", f"magnet diameters above 100 mm are not a bead's magnet, got {max(D):g}")
    lam = r.numbers("lambda_range_um", HypothesesSettings.lambda_range_um, lo=0, length=2)
    if not lam[0] < lam[1]:
        r.fail("lambda_range_um", f"needs LO < HI, got {list(lam)}")
    magnetic = r.data.get("magnetic_force", False)
    r.used.add("magnetic_force")
    if not isinstance(magnetic, bool):
        r.fail("magnetic_force", f"must be true or false, got {magnetic!r}")
    hs = HypothesesSettings(
        diameters_mm=D, lambda_range_um=lam,
        supports=r.strings("supports", HypothesesSettings.supports, choices=("clamped", "glue")),
        drive_kinds=r.strings("drive_kinds", HypothesesSettings.drive_kinds, choices=("force", "displacement")),
        forces_N=r.numbers("forces_N", (), lo=0), magnetic_force=magnetic,
        magnet_loss_factor=r.number("magnet_loss_factor", 1e-3, lo=0, lo_open=False, hi=1),
        short_mesh_factor=r.number("short_mesh_factor", SHORT_MESH_FACTOR, lo=1, lo_open=False, hi=4, hi_open=False),
        prominence_dB=r.number("prominence_dB", 3.0, lo=0, hi=60),
        depth_dB=r.number("depth_dB", 20.0, lo=0, hi=120),
        conventions=r.strings("conventions", CONVENTIONS, choices=CONVENTIONS))
    if len(hs.diameters_mm) > 30:
        r.fail("diameters_mm", f"at most 30 diameters (each is a calibrated FEM solve), got {len(hs.diameters_mm)}")
    r.finish(_known(HypothesesSettings))
    return hs
