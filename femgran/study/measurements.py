"""What the paper measured, what it only modelled, and the unknowns of the joint test: ``[joint]``.

The joint test (:mod:`femgran.study.joint`, DESIGN §6) judges every explanation on the paper's
**measurements** only, each with its own uncertainty:

- ``F`` = 10 ± 0.15 N and ``F0`` = 4 ± 0.15 N: the dynamometer's bead-magnet and bead-bead forces,
  against the forces the magnet array's field gives (3D magnetostatics) for each candidate magnet
  size and polarity;
- ``edge`` = 1870 Hz: the first resonance of the 5-bead spectrum (x drive, x velocity);
- ``dip`` = 4570 Hz: judged as the paper judged it, against the infinite lattice's ZGV frequency
  (its narrow gap); the finite chains' reading is reported beside it, not judged;
- ``gaps`` = 3: sagittal stop bands that open and close inside the measured 100 Hz - 15 kHz
  (one rule for every model: a region above a model's top band that reaches past 15 kHz is not
  a gap anyone could have seen close);
- ``short-weaker``: the 4 mm magnets' K̃_S weaker than Hertz at their own force (qualitative).

The paper's FEM frequencies (3.4 kHz, 22.7 kHz) and its fitted model's gaps are **model claims**
(:data:`PAPER_MODEL_CLAIMS`): reported in their own row, never a constraint.

This module imports only the standard library and the scene reader.
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import paper
from ._toml import _known, _Reader

__all__ = ["Measurement", "ModelClaim", "PAPER_MEASUREMENTS", "PAPER_MODEL_CLAIMS", "JointSettings", "parse_joint",
           "JOINT_DRIVE_KINDS", "POLARITIES"]

#: How the transducer drives bead 1 (:data:`femgran.lattice.chain.DRIVE_KINDS`).
JOINT_DRIVE_KINDS = ("force", "displacement", "transducer-bead")
#: Neighbouring magnets antiparallel or parallel.
POLARITIES = ("alternating", "equal")


@dataclass(frozen=True)
class Measurement:
    """One measured number with its measurement uncertainty.

    Attributes
    ----------
    name : str
        ``F``, ``F0``, ``edge``, ``dip``, ``gaps`` or ``short-weaker``.
    value : float
        The measured value in ``unit`` (a count for ``gaps``; for the qualitative ``short-weaker`` 1 when the
        4 mm magnets' K̃_S was found weaker than Hertz, as the paper's was, 0 when it was not).
    unit : str
    uncertainty : float
        The measurement's own uncertainty, absolute, in ``unit`` (the paper's ± for the forces; the
        reading of a resonance or a dip for the frequencies, see :data:`PAPER_MEASUREMENTS`).
    what : str
        What was measured and on what (one line).
    """

    name: str
    value: float
    unit: str
    uncertainty: float
    what: str


@dataclass(frozen=True)
class ModelClaim:
    """A number the paper computed, not measured: judged in its own row, never a constraint."""

    name: str
    value: float
    unit: str
    what: str


#: The paper's measurements. The frequencies' reading uncertainty: 1 % (a resonance of the lossy 5-bead
#: chain, eta = 0.01, is a peak ~1 % wide at half power; the dip is read on the same spectrum).
PAPER_MEASUREMENTS = (
    Measurement("F", 10.0, "N", 0.15, "bead-magnet pull (dynamometer), the chain on its magnet array"),
    Measurement("F0", 4.0, "N", 0.15, "bead-bead pull between neighbours (dynamometer), > 0: they attract"),
    Measurement("edge", paper.MEASURED_GAP_EDGE_HZ, "Hz", 0.01 * paper.MEASURED_GAP_EDGE_HZ,
                f"first resonance of the {paper.EDGE_CHAIN_BEADS}-bead spectrum, x drive, x velocity of the end bead"),
    Measurement("dip", paper.DIP_HZ, "Hz", 0.01 * paper.DIP_HZ,
                "dip in the spectrum, compared by the paper with the infinite lattice's ZGV gap"),
    Measurement("gaps", float(paper.SAGITTAL_GAP_COUNT), "", 0.0,
                "sagittal stop bands that open and close inside 100 Hz - 15 kHz"),
    Measurement("short-weaker", 1.0, "", 0.0,
                "the 4 mm magnets' K̃_S weaker than Hertz at their own force"),
)

#: What the paper's models say (never a constraint of the joint test).
PAPER_MODEL_CLAIMS = (
    ModelClaim("tall f_flex1", paper.TALL_FLEX1_HZ, "Hz", "the paper's FEM: first flexural mode of the tall magnet"),
    ModelClaim("short f_flex1", paper.SHORT_FLEX1_HZ, "Hz", "the paper's FEM: first flexural mode of the 4 mm magnet"),
    ModelClaim("fitted-model gaps", float(len(paper.FITTED_MODEL_GAPS_HZ)), "",
               "the sagittal gaps of the paper's fitted rigid model, " + ", ".join(
                   f"[{lo:g}, {hi:g}]" for lo, hi in paper.FITTED_MODEL_GAPS_HZ) + " Hz"),
)


@dataclass(frozen=True)
class JointSettings:
    """``[joint]``: the unknowns of the joint test and the grids they are searched on.

    Attributes
    ----------
    enabled : bool
        Whether the scene has a ``[joint]`` table (the joint test runs with ``hypothesis``).
    diameters_mm, heights_mm : tuple
        The tall magnets' (D, H) grid of FEM solves (both free; the 4 mm magnets share D).
    force_heights_mm : tuple
        Heights of the array-force grid (interpolated in log H; the 4 mm height is added).
    polarities, supports, drive_kinds : tuple
        Unknowns swept: magnet polarity, magnet support, how the transducer drives bead 1.
    lambda_range_um : tuple
        Plausible range of the rough contact's elastic length (docs/physics.md argues it from
        the AFM asperity height and contact mechanics).
    force_level : float
        Mesh level of the array forces (their error estimate enters the forces' tolerance).
    array_beads : int
        Beads of the magnetostatic chain (its middle bead and contact give F and F0).
    mesh_factor : float
        The grid's magnets are meshed this many times coarser than the default.
    fine_points : int
        Points per axis of the fine (D, log H) grid the predictions are interpolated on.
    """

    enabled: bool = False
    diameters_mm: tuple = (6.0, 8.0, 10.0, 12.0, 14.0)
    heights_mm: tuple = (8.0, 16.0, 32.0, 45.0, 64.0)
    force_heights_mm: tuple = (4.0, 8.0, 16.0, 32.0, 64.0)
    polarities: tuple = POLARITIES
    supports: tuple = ("clamped", "glue")
    drive_kinds: tuple = JOINT_DRIVE_KINDS
    lambda_range_um: tuple = (0.5, 2.0)
    force_level: float = 2.0
    array_beads: int = 5
    mesh_factor: float = 1.5
    fine_points: int = 61


def parse_joint(r: _Reader, given: bool) -> JointSettings:
    """``[joint]`` (not ``given``: disabled)."""
    if not given:
        return JointSettings()
    d = JointSettings()

    def grid(key, default, lo=0.5, hi=200.0, n_min=3):
        v = r.numbers(key, default, lo=0)
        if len(v) < n_min or list(v) != sorted(set(v)):
            r.fail(key, f"needs at least {n_min} increasing values, got {list(v)}")
        if v[0] < lo or v[-1] > hi:
            r.fail(key, f"values must lie in [{lo:g}, {hi:g}] mm, got {list(v)}")
        if len(v) > 12:
            r.fail(key, f"at most 12 values (each is a solve per support), got {len(v)}")
        return v

    lam = r.numbers("lambda_range_um", d.lambda_range_um, lo=0, length=2)
    if not lam[0] < lam[1]:
        r.fail("lambda_range_um", f"needs LO < HI, got {list(lam)}")
    s = JointSettings(
        enabled=True,
        diameters_mm=grid("diameters_mm", d.diameters_mm, hi=paper.BEAD_DIAMETER_M * 1e3 - 0.5),
        heights_mm=grid("heights_mm", d.heights_mm),
        force_heights_mm=grid("force_heights_mm", d.force_heights_mm),
        polarities=r.strings("polarities", d.polarities, choices=POLARITIES),
        supports=r.strings("supports", d.supports, choices=("clamped", "glue")),
        drive_kinds=r.strings("drive_kinds", d.drive_kinds, choices=JOINT_DRIVE_KINDS),
        lambda_range_um=lam,
        force_level=r.number("force_level", d.force_level, lo=0.7, lo_open=False, hi=4, hi_open=False),
        array_beads=r.number("array_beads", d.array_beads, lo=3, lo_open=False, hi=15, hi_open=False,
                             integer=True),
        mesh_factor=r.number("mesh_factor", d.mesh_factor, lo=1, lo_open=False, hi=4, hi_open=False),
        fine_points=r.number("fine_points", d.fine_points, lo=11, lo_open=False, hi=201, hi_open=False,
                             integer=True))
    r.finish(tuple(k for k in _known(JointSettings) if k != "enabled"))
    return s
