"""The joint test: magnet size, polarity, support, drive and contact fitted together to every measurement.

Each explanation of the soft bead-magnet shear (H0 Hertz on rigid magnets, H1 Hertz on the FEM
magnets, H2 rough contact on rigid magnets, H3 rough contact on the FEM magnets) is judged on the
paper's measurements only (:data:`femgran.study.measurements.PAPER_MEASUREMENTS`): the forces F
and F0, the 5-bead edge, the dip (the lattice's ZGV), the gap count and the short magnets' weak
K̃_S. The unknowns are searched jointly: the tall magnets' diameter D and height H (both free),
the short magnets' D (the tall ones'; height 4 mm), polarity, support, the drive (force,
displacement, or the transducer's glued bead touching bead 1), and for H2/H3 the rough contact's
λ, fitted to the edge at every other unknown and then held to its plausible range.

How (DESIGN §6): on a coarse (D, H) grid, at every polarity, support and drive, the forces come
from the array's magnetostatics (:class:`ForceGrid`, interpolated in (log D, log H)), each
hypothesis's cell is built at those forces and its features are computed exactly; every feature
is then interpolated bilinearly in (log D, log H) onto a fine grid that holds every grid point (in
the log of each positive feature; a cell across which the fitted λ jumps branch is not judged),
where each measurement's tolerance (its own uncertainty plus the spread of the prediction over the
inputs' uncertainties, :func:`frequency_tolerances`) is applied. A hypothesis's **consistent
region** is the set of fine points where every measurement holds under some polarity, support and
drive; the same search without the two force measurements (the weakest assumption) is reported
beside it.

The paper's model claims (its FEM's 3.4 kHz and 22.7 kHz, its fitted model's gaps) are checked in
their own rows at each hypothesis's best point, never as constraints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .._parallel import map_forked
from ..coupling import coupled_cell_parts
from ..lattice import bead_chain_cell
from ..lattice.features import ExtractorSettings, lattice_features
from .explanations import (
    Context,
    chain_first_resonance_Hz,
    chain_reading,
    coarse_first_resonance,
    k0_edge_Hz,
    refine_resonance,
)
from .measurements import PAPER_MEASUREMENTS, PAPER_MODEL_CLAIMS, JointSettings, Measurement, ModelClaim
from .observables import Observable
from .plan import setup_for
from .scene import Scene, short_height_mm

__all__ = ["JOINT_RESULT_TYPES", "JOINT_HYPOTHESES", "FORCE_MODEL_SPREAD", "JUMP_RATIO", "LAMBDA_SCAN_UM", "DIP_WINDOWS", "ForceGrid",
           "JointMagnets", "JointContext", "ModelFactory", "Tolerance", "JointCheck", "JointPoint", "Region",
           "HypothesisRegion", "ChainDip", "LossPoint", "LOSS_FACTORS_REL", "Discriminator", "JointResult", "frequency_tolerances",
           "closed_stop_bands", "fit_lambda_um", "fine_axis", "joint_test", "short_height_mm"]

#: name -> (title, contact model, on the FEM magnets?)
JOINT_HYPOTHESES = {
    "H0": ("Hertz-Mindlin contact on rigid magnets", "hertz", False),
    "H1": ("magnet compliance: Hertz contact on the FEM magnets (dynamic)", "hertz", True),
    "H2": ("rough contact (K̃_S = F / lambda) on rigid magnets", "rough", False),
    "H3": ("rough contact on the FEM magnets", "rough", True),
}

#: Relative spread (low, high) of the array model's F and F0 over what is not known of the steel and
#: the magnets — the 440C curve's mu_i 50-1000 and J_s 1.2-1.6 T, B_r +-2 %, a 0-30 um coating —
#: measured at the tall magnets by benchmarks/bench_array_sensitivity.py (docs/validation.md) and
#: taken to hold over the grid. For equal polarity F0 < 0 and the spread is of its magnitude.
FORCE_MODEL_SPREAD = {("F", "alternating"): (-0.127, 0.036), ("F0", "alternating"): (-0.389, 0.118),
                      ("F", "equal"): (-0.116, 0.035), ("F0", "equal"): (-0.042, 0.333)}

#: The edge's chain and reading (the paper's text: 5 beads, x drive, x velocity).
_EDGE = Observable("edge", "gap_edge", value_Hz=1870.0, beads=(5,), drive="x", velocity="x")
#: Where the ZGV of a model is looked for around the measured dip (relative).
_ZGV_WINDOW = 0.3
#: Where the edge's needed shear compliance λ / F differs by more than this factor over a grid cell's four
#: corners, the λ fit has jumped between branches (e.g. at D 12 mm λ is 10 µm at H 32 mm and 1 µm at H 45 mm,
#: where a magnet mode pulls the band down): that cell's fine points are not judged rather than interpolated.
JUMP_RATIO = 2.0


# ----------------------------------------------------------------------------- inputs


@dataclass(frozen=True, eq=False)
class ForceGrid:
    """F and F0 [N] of the magnetostatic chain over (polarity, D, H), with their relative error estimates.

    ``F_N[p, i, j]`` is ``polarities[p]``, ``D_mm[i]``, ``H_mm[j]``; :meth:`at` interpolates linearly in
    log D and log H (:meth:`at`).
    """

    polarities: tuple
    D_mm: np.ndarray
    H_mm: np.ndarray
    F_N: np.ndarray
    F0_N: np.ndarray
    F_error_rel: np.ndarray
    F0_error_rel: np.ndarray

    @classmethod
    def from_table(cls, table) -> "ForceGrid":
        """From a :class:`femgran.fem.magnetostatics.ArrayForceTable` (SI)."""
        return cls(tuple(table.polarities), np.asarray(table.D_m) * 1e3, np.asarray(table.H_m) * 1e3,
                   np.asarray(table.F_N), np.asarray(table.F0_N), np.asarray(table.F_error_estimate_rel),
                   np.asarray(table.F0_error_estimate_rel))

    def at(self, polarity: str, D_mm, H_mm) -> tuple:
        """(F, F0, F error, F0 error) at (D, H) [mm] (arrays broadcast); outside the grid: an error.

        Interpolated linearly in (log D, log H), each force in the log of its magnitude (a force grows
        about as a power of the magnet's size and saturates with H; its sign is kept when it does not
        change over the grid, else the force itself is interpolated).
        """
        D, H = np.broadcast_arrays(np.asarray(D_mm, float), np.asarray(H_mm, float))
        if (D.min() < self.D_mm[0] * (1 - 1e-9) or D.max() > self.D_mm[-1] * (1 + 1e-9)
                or H.min() < self.H_mm[0] * (1 - 1e-9) or H.max() > self.H_mm[-1] * (1 + 1e-9)):
            raise ValueError(f"(D, H) outside the force grid D {self.D_mm[0]:g}-{self.D_mm[-1]:g} mm, "
                             f"H {self.H_mm[0]:g}-{self.H_mm[-1]:g} mm")
        p = self.polarities.index(polarity)
        pts = np.stack([np.log(np.clip(D, self.D_mm[0], self.D_mm[-1])),
                        np.log(np.clip(H, self.H_mm[0], self.H_mm[-1]))], axis=-1).reshape(-1, 2)
        out = []
        for arr, signed in ((self.F_N, True), (self.F0_N, True), (self.F_error_rel, False),
                            (self.F0_error_rel, False)):
            out.append(_loglog(self.D_mm, self.H_mm, arr[p], pts, signed).reshape(D.shape))
        return tuple(out)


def _loglog(D, H, values, pts, signed: bool) -> np.ndarray:
    """``values`` (nD, nH) at ``pts`` (n, 2) of (log D, log H): linear there, in log |value| for one-signed data."""
    from scipy.interpolate import RegularGridInterpolator

    v = np.asarray(values, float)
    grid = (np.log(D), np.log(H))
    fin = v[np.isfinite(v)]
    if signed and fin.size and (np.all(fin > 0) or np.all(fin < 0)) and np.isfinite(v).all():
        sign = 1.0 if fin[0] > 0 else -1.0
        return sign * np.exp(RegularGridInterpolator(grid, np.log(np.abs(v)), method="linear")(pts))
    return RegularGridInterpolator(grid, v, method="linear")(pts)


@dataclass(frozen=True, eq=False)
class JointMagnets:
    """The FEM magnets of the grid: ``solutions[(D_mm, H_mm, support)]`` (MagnetSolution, with ``reduced``)."""

    solutions: dict

    def get(self, D_mm: float, H_mm: float, support: str):
        """The solution at one grid point (KeyError naming it when it was not solved)."""
        key = (round(float(D_mm), 9), round(float(H_mm), 9), support)
        try:
            return self.solutions[key]
        except KeyError:
            raise KeyError(f"no FEM magnet D {D_mm:g} x H {H_mm:g} mm ({support}) in the joint grid") from None


# ----------------------------------------------------------------------------- tolerances


@dataclass(frozen=True)
class Tolerance:
    """A measurement's tolerance: its own relative uncertainty plus the prediction's spread over each input.

    ``inputs`` is ((what varied, relative change of the prediction), ...); ``total_rel`` adds all in
    quadrature.
    """

    name: str
    measurement_rel: float
    inputs: tuple
    total_rel: float

    def describe(self) -> str:
        """One line: the total and what it is made of."""
        parts = ", ".join(f"{w} {100 * r:.2f} %" for w, r in self.inputs)
        return (f"{self.name}: ±{100 * self.total_rel:.2f} % = reading {100 * self.measurement_rel:.2f} % "
                f"with {parts} (in quadrature)")


def _features_at(scene: Scene, ctx: Context, F: float, F0: float, lam_um: float) -> tuple:
    """(5-bead edge, ZGV near the dip) of the rough contact at ``lam_um`` on rigid magnets."""
    fac = ModelFactory(scene, "rough", F, F0)
    cell = fac.cell(lam_um)
    return (chain_first_resonance_Hz(cell, _EDGE.beads[0], _EDGE, "force", ctx),
            _zgv_near(cell, ctx, ctx.measured["dip"].value))


def frequency_tolerances(scene: Scene, ctx: Context) -> dict:
    """{"edge": Tolerance, "dip": Tolerance}: reading plus the spread over F ± 0.15 N, F0 ± 0.15 N, the bead's
    density ± 1 %, the bead's and the magnet's moduli ± 3 % / ± 5 % and the chain's loss factor x/÷ 2.

    Each input is varied alone on the paper's own fitted model (rigid magnets, K̃_S = F / λ with λ fitted to
    the edge at the measured forces, which has the ZGV the dip is compared with), λ held.
    """
    F, F0 = ctx.measured["F"], ctx.measured["F0"]
    lam = fit_lambda_um(ModelFactory(scene, "rough", F.value, F0.value), ctx.measured["edge"].value, "force", ctx)
    if lam is None:
        raise ValueError("the rough contact reaches no 5-bead edge at the measured forces: no tolerance to derive")
    base = _features_at(scene, ctx, F.value, F0.value, lam)
    bead = scene.beads.material
    mag = scene.magnets[0].material if scene.magnets else None
    variants = [("F ± 0.15 N", [dict(F=F.value + s * F.uncertainty) for s in (-1, 1)]),
                ("F0 ± 0.15 N", [dict(F0=F0.value + s * F0.uncertainty) for s in (-1, 1)]),
                ("bead density ± 1 %", [dict(bead=replace(bead, rho=bead.rho * (1 + s * 0.01))) for s in (-1, 1)]),
                ("bead modulus ± 3 %", [dict(bead=replace(bead, E=bead.E * (1 + s * 0.03))) for s in (-1, 1)]),
                ("loss factor x/÷ 2", [dict(loss=ctx.chain_loss * f) for f in (0.5, 2.0)])]
    if mag is not None:
        variants.append(("magnet modulus ± 5 %", [dict(magnet=replace(mag, E=mag.E * (1 + s * 0.05)))
                                                  for s in (-1, 1)]))
    spreads = {"edge": [], "dip": []}
    for what, changes in variants:
        worst = [0.0, 0.0]
        for ch in changes:
            sc = scene
            if "bead" in ch:
                sc = replace(sc, beads=replace(sc.beads, material=ch["bead"]))
            if "magnet" in ch:
                sc = replace(sc, magnets=tuple(replace(m, material=ch["magnet"]) for m in sc.magnets))
            c = replace(ctx, chain_loss=ch.get("loss", ctx.chain_loss))
            got = _features_at(sc, c, ch.get("F", F.value), ch.get("F0", F0.value), lam)
            for i in (0, 1):
                if got[i] is not None and base[i] is not None:
                    worst[i] = max(worst[i], abs(got[i] / base[i] - 1))
        spreads["edge"].append((what, worst[0]))
        spreads["dip"].append((what, worst[1]))
    out = {}
    for name in ("edge", "dip"):
        m = ctx.measured[name]
        rel = m.uncertainty / m.value
        total = math.sqrt(rel**2 + sum(r**2 for _, r in spreads[name]))
        out[name] = Tolerance(name, rel, tuple(spreads[name]), total)
    return out


@dataclass(frozen=True, eq=False)
class JointContext(Context):
    """What every prediction and check of the joint test needs: the scene's reading context, the measurements
    by name and the force model's spread (:data:`FORCE_MODEL_SPREAD`)."""

    measured: dict = field(default_factory=lambda: {m.name: m for m in PAPER_MEASUREMENTS})
    force_spread: dict = field(default_factory=lambda: dict(FORCE_MODEL_SPREAD))


# ----------------------------------------------------------------------------- features of one model


def closed_stop_bands(cell, ctx: Context) -> tuple:
    """The sagittal stop bands that open and close inside the measured range (the gap from 0 Hz included).

    One rule for every model: a region above a model's top band, or a gap that closes above the top of the
    measured range, is not a gap a measured spectrum could show closing, for a rigid cell and a coupled
    one alike. Gaps narrower than twice the chain's loss factor are left out (a damped spectrum hides them).
    """
    return _lattice_reading(cell, ctx, None)[0]


def _zgv_near(cell, ctx: Context, near_Hz: float) -> float | None:
    """The lower edge of the lattice's narrow ZGV gap near ``near_Hz``: the lowest ZGV frequency within
    ±30 % of it (the ZGV points come in pairs bounding that gap, as the paper's fitted model's [4591, 4962] Hz;
    always taking the lower keeps the prediction continuous over the unknowns, where the nearest one jumps)."""
    return _lattice_reading(cell, ctx, near_Hz)[1]


def _lattice_reading(cell, ctx: Context, near_Hz: float | None) -> tuple:
    """(closed stop bands, the ZGV gap's lower edge near ``near_Hz``) from one band structure of ``cell``
    (the ZGV points do not depend on which gaps are kept)."""
    lf = lattice_features(cell, "sagittal", ctx.nk, f_max_Hz=None, min_width_rel=2 * ctx.chain_loss)
    gaps = tuple(g for g in lf.gaps_Hz if g[1] <= ctx.f_range_Hz[1])
    z = [x for x in lf.zgv_Hz if near_Hz is not None and abs(x / near_Hz - 1) <= _ZGV_WINDOW]
    return gaps, (min(z) if z else None)


@dataclass(frozen=True, eq=False)
class ModelFactory:
    """Builds a hypothesis's bead cell for one magnet at its forces: Hertz or rough contact, rigid or FEM.

    ``cell(lam_um)`` is the cell (``lam_um`` ignored for Hertz); ``hertz_rigid_edge_Hz`` the Hertz
    rigid-magnet k = 0 edge at the same forces (the "weaker than Hertz" reference). A factory remembers
    the cells it built and the readings made on them: the λ fit of every drive scans the same λ grid,
    and the short magnets' factory serves every tall height.
    """

    scene: Scene
    shear: str
    F_N: float
    F0_N: float
    solution: object = None
    magnet_loss: float = 1e-3
    _memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def _remember(self, key, make):
        if key not in self._memo:
            self._memo[key] = make()
        return self._memo[key]

    def _context_key(self, ctx) -> int:
        # readings are remembered per reading context; the memo holds ctx so its id names it while we live
        return id(self._memo.setdefault(("ctx", id(ctx)), ctx))

    def cell(self, lam_um: float | None = None):
        """The hypothesis's Bloch cell at elastic length ``lam_um`` [µm] (rough contact only)."""
        lam = lam_um if self.shear == "rough" else None
        return self._remember(("cell", lam), lambda: self._build(lam))

    def _build(self, lam_um):
        mat = self.scene.magnets[0].material if self.scene.magnets else None
        s = setup_for(self.scene, mat, self.F_N, self.shear, lambda_um=lam_um if lam_um is not None else 1.0,
                      F0_N=self.F0_N)
        if self.solution is None:
            return bead_chain_cell(s)
        # only the bead-magnet contact moves with λ: the rest of the coupled cell is built once per factory
        parts = self._remember(("parts",), lambda: coupled_cell_parts(s, self.solution.reduced, self.magnet_loss))
        return parts.cell(s.Kt_S, s.Kt_N, s.Kt_T)

    def k0_edge_Hz(self, lam_um: float | None = None) -> float:
        """The k = 0 sagittal edge of :meth:`cell` [Hz]."""
        lam = lam_um if self.shear == "rough" else None
        return self._remember(("k0", lam), lambda: k0_edge_Hz(self.cell(lam)))

    def reading(self, lam_um, n: int, obs: Observable, drive_kind: str, ctx: Context):
        """The n-bead chain of :meth:`cell` as ``obs`` reads it, decomposed once
        (:func:`~femgran.study.explanations.chain_reading`; remembered)."""
        lam = lam_um if self.shear == "rough" else None
        return self._remember(("reading", lam, n, obs, drive_kind, self._context_key(ctx)),
                              lambda: chain_reading(self.cell(lam), n, obs, drive_kind, ctx))

    def coarse_resonance(self, lam_um, n: int, obs: Observable, drive_kind: str, ctx: Context) -> tuple:
        """:func:`~femgran.study.explanations.coarse_first_resonance` of :meth:`cell` (remembered)."""
        lam = lam_um if self.shear == "rough" else None
        return self._remember(("coarse", lam, n, obs, drive_kind, self._context_key(ctx)),
                              lambda: coarse_first_resonance(self.cell(lam), n, obs, drive_kind, ctx,
                                                             k0_Hz=self.k0_edge_Hz(lam),
                                                             response=self.reading(lam, n, obs, drive_kind, ctx)))

    def first_resonance_Hz(self, lam_um, n: int, obs: Observable, drive_kind: str, ctx: Context) -> float | None:
        """:func:`~femgran.study.explanations.chain_first_resonance_Hz` of :meth:`cell` (remembered)."""
        lam = lam_um if self.shear == "rough" else None
        return self._remember(("first", lam, n, obs, drive_kind, self._context_key(ctx)),
                              lambda: refine_resonance(self.cell(lam), n, obs, drive_kind, ctx,
                                                       self.coarse_resonance(lam, n, obs, drive_kind, ctx),
                                                       self.reading(lam, n, obs, drive_kind, ctx)))

    def hertz_rigid_edge_Hz(self) -> float:
        """The k = 0 edge of Hertz contact on a rigid magnet at these forces [Hz]."""
        return self._remember(("hertz-rigid",), lambda: k0_edge_Hz(replace(self, shear="hertz", solution=None).cell()))


#: The λ [µm] the fit scans before it refines (a log grid: the chain's first resonance need not fall
#: monotonically with λ — a stiff contact can bring another mode below the edge's). 0.1–100 µm: from 7x
#: stiffer than Hertz (λ ≈ 0.72 µm at 10 N) to 140x softer; above, no contact of these beads could be.
LAMBDA_SCAN_UM = tuple(float(x) for x in np.logspace(-1, 2, 10))


def fit_lambda_um(factory: ModelFactory, target_Hz: float, drive_kind: str, ctx: Context,
                  rtol: float = 1e-4, scan_um: tuple = LAMBDA_SCAN_UM) -> float | None:
    """The rough contact's λ [µm] at which the 5-bead chain's first resonance is ``target_Hz`` (None: none).

    The first resonance E(λ) is read on the log grid ``scan_um`` from its top down, up to the first bracket
    where it crosses the target: the one at the largest λ (the softest contact that reproduces the edge, on the branch where E
    falls as the contact softens) is refined by secant steps on log E(log λ) (E ∝ λ^(-1/2) there).
    """
    n = _EDGE.beads[0]

    def edge(lam):
        return factory.first_resonance_Hz(lam, n, _EDGE, drive_kind, ctx)

    # The scan reads each first resonance on the coarse grid; the refinement moves it by at most one coarse
    # step, so it is refined only where that could move it across the target: the brackets (and so the
    # root) are those of fully refined readings.
    lams = list(scan_um)

    def scan_reading(lam):
        coarse = factory.coarse_resonance(lam, n, _EDGE, drive_kind, ctx)
        near = coarse[0] is not None and abs(coarse[0] - target_Hz) <= 2 * coarse[1]
        return edge(lam) if near else coarse[0]

    # the bracket at the largest λ is wanted: the scan reads from the top down and stops at the first one
    bracket = None
    Eb = scan_reading(lams[-1])
    for i in range(len(lams) - 1, 0, -1):
        a, b = scan_reading(lams[i - 1]), Eb
        if a is not None and b is not None and a >= target_Hz >= b and a > b:
            bracket = (i - 1, i)
            break
        Eb = a
    if bracket is None:
        return None
    # the bracket's ends enter the secant steps: their refined readings
    (a, Ea), (b, Eb) = ((lams[i], edge(lams[i])) for i in bracket)
    if Ea is None or Eb is None:
        return None
    for _ in range(20):
        s = (math.log(Eb) - math.log(Ea)) / (math.log(b) - math.log(a))
        c = math.exp(math.log(b) + (math.log(target_Hz) - math.log(Eb)) / s)
        if not (min(a, b) <= c <= max(a, b)):  # keep inside the bracket (bisect in log)
            c = math.sqrt(a * b)
        Ec = edge(c)
        if Ec is None:
            return None
        if abs(Ec / target_Hz - 1) <= rtol:
            return c
        if Ec > target_Hz:  # the root lies between c and the larger λ
            a, Ea = c, Ec
        else:
            b, Eb = c, Ec
        if Ea <= Eb:
            return None
    return None


# ----------------------------------------------------------------------------- results


@dataclass(frozen=True)
class JointCheck:
    """One measurement (or model claim) at one point: measured, predicted, residual, tolerance, consistent."""

    name: str
    measured: float
    predicted: float | None
    residual_rel: float | None
    tolerance_rel: float | None
    consistent: bool
    unit: str = ""


@dataclass(frozen=True)
class JointPoint:
    """A hypothesis at one point of the unknowns (values interpolated from the grid), with its checks."""

    D_mm: float
    H_mm: float
    polarity: str
    support: str | None
    drive_kind: str
    lambda_um: float | None
    F_N: float
    F0_N: float
    checks: tuple
    claims: tuple = ()

    def describe(self) -> str:
        """One line: the unknowns' values."""
        parts = [f"D {self.D_mm:.2f} mm", f"H {self.H_mm:.3g} mm", f"{self.polarity} polarity"]
        if self.support:
            parts.append(self.support)
        parts.append(f"{self.drive_kind} drive")
        if self.lambda_um is not None:
            parts.append(f"λ {self.lambda_um:.3g} µm")
        return ", ".join(parts)

    @property
    def failing(self) -> tuple:
        """Names of the measurements that fail here."""
        return tuple(c.name for c in self.checks if not c.consistent)


@dataclass(frozen=True, eq=False)
class HypothesisRegion:
    """One hypothesis over the joint grid: where every measurement holds, and its best point.

    ``ok[name]`` are boolean arrays (nP, nS, nK, nD_fine, nH_fine) per measurement (``lambda`` is the
    plausible-range condition of H2/H3); ``region`` is their conjunction.
    """

    name: str
    title: str
    judged: bool
    note: str
    supports: tuple
    ok: dict
    region: np.ndarray
    best: JointPoint | None
    D_range_mm: tuple | None
    H_range_mm: tuple | None
    lambda_range_um: tuple | None
    lambda_fitted_um: tuple | None
    variants: tuple  # (polarity, support, drive) that have consistent points
    #: the predictions on the fine grid, (nP, nS, nK, nD, nH): ``edge``, ``zgv``, ``lam`` [Hz, Hz, µm], ``drop``
    #: (the short magnets' edge against Hertz, relative) and ``ngap`` (closed stop bands, nearest grid point)
    fields: dict = field(default_factory=dict)
    #: the same search without the two force measurements (the weakest assumption: see the report)
    without_forces: "Region | None" = None
    #: the grid's bounds the consistent region reaches (it may continue beyond them)
    at_edge: tuple = ()
    #: the finite chains' dip readings at the best point (:class:`ChainDip`), reported, not judged
    chain_dips: tuple = ()
    #: the best point's nearest grid point at each chain loss factor of :data:`LOSS_FACTORS_REL` (:class:`LossPoint`)
    loss_sweep: tuple = ()

    def loss_changes_verdict(self) -> bool:
        """Whether some swept loss factor changes which measurements fail at the closest point."""
        return len({lp.failing for lp in self.loss_sweep}) > 1

    @property
    def consistent(self) -> bool:
        """Whether some point meets every measurement."""
        return bool(self.judged and self.region.any())

    def summary(self) -> str:
        """One sentence: where the hypothesis holds, or what it fails."""
        if not self.judged:
            return f"{self.name}: not judged ({self.note})."
        if self.consistent:
            return (f"{self.name} meets every measurement for "
                    f"{_extent(self.D_range_mm, self.H_range_mm, self.lambda_range_um, self.variants)}"
                    f"{_edge_note(self.at_edge)}.")
        b = self.best
        return (f"{self.name} meets every measurement nowhere on the grid; at its closest ({b.describe()}) it "
                f"fails {', '.join(b.failing)}.")

    def summary_without_forces(self) -> str | None:
        """One sentence: the verdict when the two force measurements are not held against the model."""
        w = self.without_forces
        if not self.judged or w is None:
            return None
        if w.any:
            return (f"Without F and F0, {self.name} meets every other measurement for "
                    f"{_extent(w.D_range_mm, w.H_range_mm, w.lambda_range_um, w.variants)}{_edge_note(w.at_edge)}; "
                    f"the array model puts "
                    f"F = {w.best.F_N:.1f} N and F0 = {w.best.F0_N:.2f} N at its best point ({w.best.describe()}).")
        rest = [f for f in w.best.failing if f in w.measurements]
        return (f"Without F and F0, {self.name} still meets the rest nowhere; at its closest ({w.best.describe()}) it "
                f"fails {', '.join(rest)}.")


@dataclass(frozen=True)
class Discriminator:
    """A measurement not yet made, predicted by each surviving hypothesis: at its best point, and over the fine
    points of its region, interpolated from the grid points around it (``predicted_range_Hz``: ((hypothesis,
    lowest, highest, points predicted, points in the region), ...); lowest and highest None where no point has
    a prediction)."""

    name: str
    what: str
    predicted_Hz: tuple  # ((hypothesis, value or None), ...)
    tolerance_rel: float
    predicted_range_Hz: tuple = ()

    @property
    def spread_rel(self) -> float | None:
        """(max - min) / mean of the best points' predictions."""
        v = [x for _, x in self.predicted_Hz if x is not None]
        return None if len(v) < 2 else (max(v) - min(v)) / (sum(v) / len(v))

    @property
    def separation_rel(self) -> float | None:
        """The narrowest gap between any two hypotheses' ranges, over that pair's mean (negative or zero: they
        overlap); None without two ranges, or when a region has points without a prediction (nothing is then
        known of them)."""
        if len(self.predicted_range_Hz) < 2 or any(lo is None or n < total
                                                   for _, lo, _, n, total in self.predicted_range_Hz):
            return None
        rs = [(lo, hi) for _, lo, hi, _, _ in self.predicted_range_Hz]
        return min((max(p[0], q[0]) - min(p[1], q[1])) / (0.25 * (p[0] + p[1] + q[0] + q[1]))
                   for k, p in enumerate(rs) for q in rs[k + 1:])

    @property
    def separates(self) -> bool:
        """Whether every two hypotheses differ by more than twice the measurement's tolerance: at their best
        points and, when they have regions, everywhere in them (every point predicted, the ranges that far
        apart)."""
        s = self.spread_rel
        if s is None or s <= 2 * self.tolerance_rel:
            return False
        if not self.predicted_range_Hz:
            return True
        g = self.separation_rel
        return g is not None and g > 2 * self.tolerance_rel


@dataclass(frozen=True, eq=False)
class JointResult:
    """The joint test's answer."""

    measurements: tuple
    claims: tuple
    tolerances: dict
    settings: JointSettings
    D_mm: np.ndarray  # fine grid
    H_mm: np.ndarray
    polarities: tuple
    drive_kinds: tuple
    F_N: np.ndarray  # (nP, nD, nH) on the fine grid
    F0_N: np.ndarray
    F_ok: np.ndarray
    F0_ok: np.ndarray
    regions: tuple
    discriminators: tuple
    forces: ForceGrid

    def region(self, name: str) -> HypothesisRegion:
        """The region of one hypothesis."""
        return next(r for r in self.regions if r.name == name)

    def sentence(self) -> str:
        """The answer in one sentence."""
        judged = [r for r in self.regions if r.judged]
        good = [r for r in judged if r.consistent]
        if len(good) == 1:
            g = good[0]
            return (f"Of the {len(judged)} explanations judged, only {g.name} ({g.title}) meets every measurement "
                    f"(F, F0, edge, dip, gap count, short magnets) at once, for D {g.D_range_mm[0]:.1f}-"
                    f"{g.D_range_mm[1]:.1f} mm and H {g.H_range_mm[0]:.3g}-{g.H_range_mm[1]:.3g} mm.")
        if good:
            sep = [d for d in self.discriminators if d.separates]
            tell = (f"; {sep[0].what} would tell them apart" if sep else
                    "; no measurement femgran predicts separates them by more than its tolerance")
            return (f"{', '.join(g.name for g in good)} each meet every measurement somewhere in the unknowns"
                    f"{tell}.")
        closest = min(judged, key=lambda r: len(r.best.failing)) if judged else None
        if closest is None:
            return "No explanation could be judged."
        free = [r for r in judged if r.without_forces is not None and r.without_forces.any]
        tail = (f"; without the two measured forces, {', '.join(r.name for r in free)} "
                f"{'meets' if len(free) == 1 else 'meet'} every other measurement" if free else
                "; even without the two measured forces none meets the rest")
        return (f"No explanation meets every measurement at once: the closest, {closest.name} ({closest.title}), "
                f"still fails {', '.join(closest.best.failing)} at {closest.best.describe()}{tail}.")


def _edge_note(edges) -> str:
    return f" (it reaches the grid's {' and '.join(edges)}: it may continue beyond)" if edges else ""


def _extent(D, H, lam, variants) -> str:
    """D, H (and λ) ranges and the variants, in words."""
    lam_txt = f", λ {lam[0]:.3g}-{lam[1]:.3g} µm" if lam else ""
    kinds = sorted({f"{p}{'/' + s if s else ''}/{k}" for p, s, k in variants})
    return f"D {D[0]:.2f}-{D[1]:.2f} mm, H {H[0]:.3g}-{H[1]:.3g} mm{lam_txt} ({'; '.join(kinds)})"


# ----------------------------------------------------------------------------- the test


def joint_test(scene: Scene, forces: ForceGrid, magnets: JointMagnets | None = None,
               progress=lambda msg: None, measurements: tuple = PAPER_MEASUREMENTS,
               force_spread: dict | None = None) -> JointResult:
    """Every hypothesis judged on every measurement over the joint unknowns (module docstring).

    Parameters
    ----------
    scene : Scene
        Its ``[joint]`` settings (grids and unknowns), beads, magnets (the first is the tall one, the
        one named ``short`` or the second the 4 mm one), chain loss and frequency range.
    forces : ForceGrid
        The array forces over the scene's ``force_heights_mm`` (with the short height) and diameters.
    magnets : JointMagnets, optional
        The FEM magnets of the grid (every D x H x support, and every D x short height x support);
        without them H1 and H3 are not judged.
    measurements : tuple of Measurement
        What is judged (default the paper's; a test plants its own).
    force_spread : dict, optional
        The force model's relative spread per (``F``/``F0``, polarity) (default :data:`FORCE_MODEL_SPREAD`).
    """
    js = scene.joint
    hs = scene.hypotheses
    ctx = JointContext(scene.study.f_range_Hz, scene.chain.loss_factor,
                       ExtractorSettings(prominence_dB=hs.prominence_dB, depth_dB=hs.depth_dB), nk=scene.study.nk,
                       measured={m.name: m for m in measurements},
                       force_spread=dict(FORCE_MODEL_SPREAD if force_spread is None else force_spread))
    progress("joint test: tolerances (each input's spread on Hertz contact, rigid magnets)")
    tol = frequency_tolerances(scene, ctx)
    Dc, Hc = np.array(js.diameters_mm, float), np.array(js.heights_mm, float)
    H_short = short_height_mm(scene)
    nf = js.fine_points
    Df, Hf = fine_axis(Dc, nf), fine_axis(Hc, nf)
    DD, HH = np.meshgrid(Df, Hf, indexing="ij")
    pols = js.polarities
    F_f = np.empty((len(pols), Df.size, Hf.size))
    F0_f = np.empty_like(F_f)
    F_ok = np.empty(F_f.shape, bool)
    F0_ok = np.empty_like(F_ok)
    mF, mF0 = ctx.measured["F"], ctx.measured["F0"]
    for p, pol in enumerate(pols):
        F, F0, eF, eF0 = forces.at(pol, DD, HH)
        F_f[p], F0_f[p] = F, F0
        F_ok[p] = _force_ok(F, eF, mF, ctx.force_spread[("F", pol)])
        F0_ok[p] = _force_ok(F0, eF0, mF0, ctx.force_spread[("F0", pol)])
    judged = {name: h for name, h in JOINT_HYPOTHESES.items() if not (h[2] and magnets is None)}
    for name, (title, _, fem) in judged.items():
        progress(f"joint test: {name} ({title}) over {len(Dc)} x {len(Hc)} (D, H), {len(pols)} polarities"
                 + (f", {len(js.supports)} supports" if fem else "") + f", {len(js.drive_kinds)} drives")
    # every hypothesis's grid columns are independent: one pool of forked workers shares them all
    tasks = [(name, p, i) for name in judged for p in range(len(pols)) for i in range(len(Dc))]

    def column(t):
        name, p, i = tasks[t]
        _, shear, fem = judged[name]
        return _grid_column(scene, ctx, shear, fem, forces, magnets, Dc, Hc, H_short, p, i)

    columns = {name: {} for name in judged}
    for (name, p, i), col in zip(tasks, map_forked(column, len(tasks))):
        columns[name][(p, i)] = col
    regions = []
    for name, (title, shear, fem) in JOINT_HYPOTHESES.items():
        if name not in judged:
            regions.append(_not_judged(name, title, "no FEM magnets in this run"))
            continue
        regions.append(_hypothesis_region(scene, ctx, tol, name, title, shear, fem, columns[name], magnets, Dc,
                                          Hc, H_short, Df, Hf, F_f, F0_f, F_ok, F0_ok))
    progress("joint test: the finite chains' dip readings, the loss factor swept at each closest point, and what "
             "would tell the survivors apart")
    # independent of each other: one pool of forked workers for every judged region's dips and loss sweep and
    # every discriminated region's predictions
    judged_at = [i for i, r in enumerate(regions) if r.judged]
    chosen = _discriminated(regions)
    fine = _Fine(Dc, Hc, Df, Hf)

    def tail(t):
        if t < len(judged_at):
            r = regions[judged_at[t]]
            return (_chain_dips(scene, ctx, r, forces, magnets, Dc, Hc, H_short),
                    _loss_sweep(scene, ctx, tol, r, forces, magnets, Dc, Hc, H_short))
        r, b, mask = chosen[t - len(judged_at)]
        return _discriminated_values(scene, ctx, r, b, mask, forces, magnets, Dc, Hc, H_short, fine)

    done = map_forked(tail, len(judged_at) + len(chosen))
    for i, (dips, sweep) in zip(judged_at, done):
        regions[i] = replace(regions[i], chain_dips=dips, loss_sweep=sweep)
    disc = _discriminators(tol, [r for r, _, _ in chosen], done[len(judged_at):])
    return JointResult(tuple(measurements), PAPER_MODEL_CLAIMS, tol, js, Df, Hf, pols, js.drive_kinds, F_f, F0_f,
                       F_ok, F0_ok, tuple(regions), tuple(disc), forces)


def _force_ok(pred, err, m: Measurement, spread: tuple):
    """The measured force lies inside the prediction's band: its error estimate and the model's spread,
    widened by the measurement's uncertainty (a repelling pair never matches an attracting measurement)."""
    pred = np.asarray(pred, float)
    err = np.nan_to_num(np.asarray(err, float), nan=1.0)
    mag = np.abs(pred)
    lo = mag * (1 + spread[0] - err) - m.uncertainty
    hi = mag * (1 + spread[1] + err) + m.uncertainty
    return (np.sign(pred) == np.sign(m.value)) & (lo <= m.value) & (m.value <= hi)


def _force_tolerance(ctx, name: str, pols) -> np.ndarray:
    """A force's relative tolerance per polarity (measurement plus the model's widest spread), for ranking."""
    m = ctx.measured[name]
    return np.array([abs(m.uncertainty / m.value) + max(abs(x) for x in ctx.force_spread[(name, p)]) + 1e-3
                     for p in pols])[:, None, None]


def _not_judged(name, title, note) -> HypothesisRegion:
    return HypothesisRegion(name, title, False, note, (), {}, np.zeros((0,), bool), None, None, None, None, None, ())


def _point_features(fac: ModelFactory, short: ModelFactory, drive_kind: str, ctx: Context, lattice_memo: dict):
    """(lambda, edge, zgv, n closed gaps, gaps, short drop) of one model at one drive."""
    lam = None
    if fac.shear == "rough":
        lam = fit_lambda_um(fac, ctx.measured["edge"].value, drive_kind, ctx)
        if lam is None:
            return (None, None, None, None, (), None)
        key = ("rough", lam)
    else:
        key = ("hertz",)
    edge = fac.first_resonance_Hz(lam, _EDGE.beads[0], _EDGE, drive_kind, ctx)
    if key not in lattice_memo:  # the lattice does not depend on the drive
        gaps, zgv = _lattice_reading(fac.cell(lam), ctx, ctx.measured["dip"].value)  # one band structure for both
        drop = short.k0_edge_Hz(lam) / short.hertz_rigid_edge_Hz() - 1
        lattice_memo[key] = (zgv, len(gaps), gaps, drop)
    zgv, n, gaps, drop = lattice_memo[key]
    return (lam, edge, zgv, n, gaps, drop)


def _grid_column(scene, ctx, shear, fem, forces, magnets, Dc, Hc, H_short, p, i) -> tuple:
    """Every feature of one hypothesis at one polarity and diameter, exactly: ([(index (p, s, k, i, j),
    :func:`_point_features`)], the array's F at each height) — one task of the grid's pool."""
    js = scene.joint
    pol, D = js.polarities[p], Dc[i]
    supports = js.supports if fem else (None,)
    loss = scene.hypotheses.magnet_loss_factor
    Fs, F0s, _, _ = (float(x) for x in forces.at(pol, D, H_short))
    # the short magnets' factories serve every tall height (they remember their cells and readings)
    sfacs = [ModelFactory(scene, shear, Fs, F0s, magnets.get(D, H_short, sup) if fem else None, loss)
             for sup in supports]
    found, F_col = [], []
    for j, H in enumerate(Hc):
        F, F0, _, _ = (float(x) for x in forces.at(pol, D, H))
        F_col.append(F)
        if F <= 0 or F0 <= 0 or Fs <= 0 or F0s <= 0:  # the beads repel: no chain to predict
            continue
        for s, sup in enumerate(supports):
            fac = ModelFactory(scene, shear, F, F0, magnets.get(D, H, sup) if fem else None, loss)
            memo = {}
            for k, dk in enumerate(js.drive_kinds):
                found.append(((p, s, k, i, j), _point_features(fac, sfacs[s], dk, ctx, memo)))
    return found, F_col


def _model_checks(ctx, tol, lambda_range_um, shear, edge, zgv, n_gaps, drop, lam) -> dict:
    """Every measurement but the forces, judged on a model's features (arrays or numbers; NaN, a feature the
    model does not have, fails): {name: bool array} in the order edge, dip, gaps, short-weaker, (lambda)."""
    edge, zgv, n_gaps, drop, lam = (np.asarray(x, dtype=float) for x in (edge, zgv, n_gaps, drop, lam))
    me, md = ctx.measured["edge"], ctx.measured["dip"]
    ok = {
        "edge": np.abs(edge / me.value - 1) <= tol["edge"].total_rel,
        "dip": np.abs(zgv / md.value - 1) <= tol["dip"].total_rel,
        "gaps": n_gaps == ctx.measured["gaps"].value,
        # measured 1: the 4 mm magnets' edge lies below Hertz's by more than the edge tolerance; 0: it does not
        "short-weaker": (drop < -tol["edge"].total_rel if ctx.measured["short-weaker"].value >= 0.5
                         else drop >= -tol["edge"].total_rel),
    }
    if shear == "rough":
        ok["lambda"] = (lam >= lambda_range_um[0]) & (lam <= lambda_range_um[1])
    return ok


def _hypothesis_region(scene, ctx, tol, name, title, shear, fem, columns, magnets, Dc, Hc, H_short, Df, Hf,
                       F_f, F0_f, F_ok, F0_ok) -> HypothesisRegion:
    """One hypothesis judged over the fine grid from its grid ``columns`` ({(p, i): :func:`_grid_column`})."""
    js = scene.joint
    pols, drives = js.polarities, js.drive_kinds
    supports = js.supports if fem else (None,)
    shape = (len(pols), len(supports), len(drives), len(Dc), len(Hc))
    lam, edge, zgv, ngap, drop = (np.full(shape, np.nan) for _ in range(5))
    F_c = np.full((len(pols), len(Dc), len(Hc)), np.nan)  # the array's F at the grid points
    gaps = np.empty(shape, object)
    for (p, i), (found, F_col) in columns.items():
        F_c[p, i] = F_col
        for idx, (la, e, z, n, g, dr) in found:
            lam[idx] = np.nan if la is None else la
            edge[idx] = np.nan if e is None else e
            zgv[idx] = np.nan if z is None else z
            ngap[idx] = np.nan if n is None else n
            drop[idx] = np.nan if dr is None else dr
            gaps[idx] = g
    # onto the fine grid: linear in (D, log H); the log of the positive frequencies and lengths
    fine = _Fine(Dc, Hc, Df, Hf)
    e_f = fine.positive(edge)
    z_f = fine.positive(zgv)
    # λ / F is the shear compliance the edge needs: smooth on one branch, a jump where the fit changes branch
    l_f = fine.positive(lam, jump=lam / F_c[:, None, None], max_ratio=JUMP_RATIO)
    d_f = fine.linear(drop)
    n_f = fine.nearest(ngap)
    ok = {"F": np.broadcast_to(F_ok[:, None, None], e_f.shape),
          "F0": np.broadcast_to(F0_ok[:, None, None], e_f.shape),
          **_model_checks(ctx, tol, js.lambda_range_um, shear, e_f, z_f, n_f, d_f, l_f)}
    fields = dict(edge=e_f, zgv=z_f, lam=l_f, drop=d_f, ngap=n_f)
    args = (scene, ctx, tol, fields, F_f, F0_f, Df, Hf, pols, supports, drives, gaps, fine, magnets, Dc, Hc, H_short,
            shear)
    full = _region_of(ok, tuple(ok), *args)
    # the forces are the weakest assumption (a dynamometer's pull-off force against the model's static
    # contact force, the steel's curve): the same search without them
    free = _region_of(ok, tuple(k for k in ok if k not in ("F", "F0")), *args)
    fitted = l_f[np.isfinite(l_f)]
    lam_fitted = (float(fitted.min()), float(fitted.max())) if shear == "rough" and fitted.size else None
    return HypothesisRegion(name, title, True, "", supports, ok, full.mask, full.best, full.D_range_mm,
                            full.H_range_mm, full.lambda_range_um, lam_fitted, full.variants, fields, free,
                            full.at_edge)


@dataclass(frozen=True, eq=False)
class Region:
    """Where a set of measurements all hold: the mask (nP, nS, nK, nD, nH), its best point and its extent."""

    measurements: tuple  # the names judged
    mask: np.ndarray
    best: JointPoint
    D_range_mm: tuple | None
    H_range_mm: tuple | None
    lambda_range_um: tuple | None
    variants: tuple
    at_edge: tuple = ()  # the grid's bounds the region reaches ("smallest D", ...): it may continue beyond

    @property
    def any(self) -> bool:
        """Whether some point meets every one of ``measurements``."""
        return bool(self.mask.any())


def _region_of(ok, judged, scene, ctx, tol, fields, F_f, F0_f, Df, Hf, pols, supports, drives, gaps, fine, magnets,
               Dc, Hc, H_short, shear) -> Region:
    """The region where every measurement named in ``judged`` holds, its best point (with every check and the
    model claims there)."""
    mask = np.logical_and.reduce([np.asarray(ok[k]) for k in judged])
    best = _best_point(scene, ctx, tol, ok, judged, mask, fields, F_f, F0_f, Df, Hf, pols, supports, drives, gaps,
                       fine)
    if magnets is not None:
        best = replace(best, claims=_flex_claims(scene, magnets, best, Dc, Hc, H_short) + best.claims)
    variants = tuple(sorted({(pols[p], supports[s], drives[k]) for p, s, k in
                             zip(*np.nonzero(mask.any(axis=(3, 4))))}, key=str))
    if mask.any():
        ii, jj = np.nonzero(mask.any(axis=(0, 1, 2)))
        D_range = (float(Df[ii.min()]), float(Df[ii.max()]))
        H_range = (float(Hf[jj.min()]), float(Hf[jj.max()]))
        lam_in = fields["lam"][mask] if shear == "rough" else np.array([])
        lam_range = (float(np.nanmin(lam_in)), float(np.nanmax(lam_in))) if lam_in.size else None
        edges = tuple(name for name, hit in (("smallest D", ii.min() == 0), ("largest D", ii.max() == Df.size - 1),
                                             ("smallest H", jj.min() == 0), ("largest H", jj.max() == Hf.size - 1))
                      if hit)
    else:
        D_range = H_range = lam_range = None
        edges = ()
    return Region(tuple(judged), mask, best, D_range, H_range, lam_range, variants, edges)


def fine_axis(coarse: np.ndarray, n: int) -> np.ndarray:
    """About ``n`` points log-spaced over ``coarse``'s range that include every coarse value: each coarse
    interval is divided alike in log, so every grid point, solved exactly, is also a fine point."""
    per = max(1, math.ceil((n - 1) / (coarse.size - 1)))
    logs = [np.linspace(math.log(a), math.log(b), per + 1)[:-1] for a, b in zip(coarse[:-1], coarse[1:])]
    out = np.exp(np.concatenate(logs + [[math.log(coarse[-1])]]))
    out[::per] = coarse  # the grid points themselves, not their round-off
    return out


@dataclass(frozen=True, eq=False)
class _Fine:
    """Interpolation of coarse (..., nD, nH) fields onto the fine grid: bilinear in (log D, log H).

    Only the corners with a positive weight take part, so a fine point on a grid line or at a grid point
    takes the exact values there even when a neighbour across the line has none (NaN).
    """

    Dc: np.ndarray
    Hc: np.ndarray
    Df: np.ndarray
    Hf: np.ndarray

    def _weights(self):
        def axis(c, f):
            i = np.clip(np.searchsorted(c, f, side="right") - 1, 0, c.size - 2)
            t = (np.log(f) - np.log(c[i])) / (np.log(c[i + 1]) - np.log(c[i]))
            return i, np.clip(t, 0.0, 1.0)
        i, t = axis(self.Dc, self.Df)
        j, u = axis(self.Hc, self.Hf)
        corners = [(0, 0, (1 - t)[:, None] * (1 - u)[None, :]), (1, 0, t[:, None] * (1 - u)[None, :]),
                   (0, 1, (1 - t)[:, None] * u[None, :]), (1, 1, t[:, None] * u[None, :])]
        return i, j, corners

    def linear(self, a: np.ndarray) -> np.ndarray:
        """Bilinear in (log D, log H); NaN where a corner of positive weight is NaN."""
        i, j, corners = self._weights()
        out = np.zeros(a.shape[:-2] + (self.Df.size, self.Hf.size))
        for di, dj, w in corners:
            v = a[..., i[:, None] + di, j[None, :] + dj]
            out += np.where(w > 0, w * np.where(np.isnan(v), 0.0, v), 0.0)
            out[..., (w > 0) & np.isnan(v)] = np.nan
        return out

    def positive(self, a: np.ndarray, jump: np.ndarray | None = None, max_ratio: float = 2.0) -> np.ndarray:
        """Bilinear in the logs of (D, H) and of the (positive) values: exact for a power law.

        ``jump``: a positive grid quantity (shaped like ``a``) that varies slowly on one branch of ``a``; a fine
        point whose corners of positive weight differ in it by more than ``max_ratio`` is NaN — ``a`` jumps
        there (a fitted λ from one branch to another) and no interpolation follows a jump: it is not judged.
        """
        with np.errstate(invalid="ignore", divide="ignore"):
            out = np.exp(self.linear(np.log(a)))
            if jump is not None:
                out[self.cell_ratio(jump) > max_ratio] = np.nan
        return out

    def cell_ratio(self, a: np.ndarray) -> np.ndarray:
        """max / min of ``a`` over each fine point's corners of positive weight (a NaN one counts as a jump)."""
        i, j, corners = self._weights()
        hi = np.full(a.shape[:-2] + (self.Df.size, self.Hf.size), -np.inf)
        lo = np.full_like(hi, np.inf)
        nan = np.zeros(hi.shape, bool)
        for di, dj, w in corners:
            v = a[..., i[:, None] + di, j[None, :] + dj]
            used = np.broadcast_to(w > 0, v.shape)
            nan |= used & np.isnan(v)
            vv = np.where(used & ~np.isnan(v), v, np.nan)
            hi = np.fmax(hi, vv)
            lo = np.fmin(lo, vv)
        with np.errstate(invalid="ignore", divide="ignore"):
            r = hi / lo
        return np.where(nan, np.inf, r)

    def nearest(self, a: np.ndarray) -> np.ndarray:
        i = np.abs(np.log(self.Df)[:, None] - np.log(self.Dc)[None, :]).argmin(axis=1)
        j = np.abs(np.log(self.Hf)[:, None] - np.log(self.Hc)[None, :]).argmin(axis=1)
        return a[..., i[:, None], j[None, :]]

    def corners(self, mask: np.ndarray) -> list:
        """The grid points (..., i, j) whose values reach the fine points where ``mask`` (..., nDf, nHf) holds:
        the corners of positive weight of each, sorted, without repeats."""
        gi, gj, corners = self._weights()
        idx = np.argwhere(mask)
        lead, fi, fj = idx[:, :-2], idx[:, -2], idx[:, -1]
        parts = [np.column_stack([lead[w[fi, fj] > 0], gi[fi][w[fi, fj] > 0] + di, gj[fj][w[fi, fj] > 0] + dj])
                 for di, dj, w in corners]
        allc = np.concatenate(parts) if parts else np.empty((0, mask.ndim), int)
        return [tuple(int(x) for x in row) for row in np.unique(allc, axis=0)]

    def nearest_index(self, fi: int, fj: int) -> tuple:
        return (int(np.abs(self.Dc - self.Df[fi]).argmin()), int(np.abs(np.log(self.Hc / self.Hf[fj])).argmin()))


def _best_point(scene, ctx, tol, ok, judged, region, fields, F_f, F0_f, Df, Hf, pols, supports, drives, gaps,
                fine) -> JointPoint:
    """The region's most central point (smallest worst normalised residual of the ``judged`` measurements);
    outside any region, the point failing the fewest of them, then with the smallest worst residual. Every
    check of ``ok`` is reported there."""
    me, md, mF, mF0 = (ctx.measured[n] for n in ("edge", "dip", "F", "F0"))
    shape = region.shape
    with np.errstate(invalid="ignore"):
        r_edge = np.abs(fields["edge"] / me.value - 1) / tol["edge"].total_rel
        r_dip = np.abs(fields["zgv"] / md.value - 1) / tol["dip"].total_rel
        r_F = np.broadcast_to((np.abs(F_f / mF.value - 1) / _force_tolerance(ctx, "F", pols))[:, None, None],
                              shape)
        r_F0 = np.broadcast_to((np.abs(F0_f / mF0.value - 1) / _force_tolerance(ctx, "F0", pols))[:, None, None],
                               shape)
        parts = [r_edge, r_dip] + ([r_F] if "F" in judged else []) + ([r_F0] if "F0" in judged else [])
        worst = np.nan_to_num(np.maximum.reduce(parts), nan=1e9)
    n_fail = sum((~np.asarray(ok[k])).astype(int) for k in judged)
    score = np.where(region, worst, 1e12 + n_fail * 1e10 + np.minimum(worst, 1e9))
    idx = np.unravel_index(int(np.argmin(score)), shape)
    p, s, k, fi, fj = idx
    ci, cj = fine.nearest_index(fi, fj)
    lam = fields["lam"][idx]
    checks = (
        JointCheck("F", mF.value, float(F_f[p, fi, fj]), float(F_f[p, fi, fj]) / mF.value - 1, None,
                   bool(ok["F"][idx]), "N"),
        JointCheck("F0", mF0.value, float(F0_f[p, fi, fj]), float(F0_f[p, fi, fj]) / mF0.value - 1, None,
                   bool(ok["F0"][idx]), "N"),
        _freq_check("edge", me, fields["edge"][idx], tol["edge"].total_rel, ok["edge"][idx]),
        _freq_check("dip", md, fields["zgv"][idx], tol["dip"].total_rel, ok["dip"][idx]),
        JointCheck("gaps", ctx.measured["gaps"].value, None if not np.isfinite(fields["ngap"][idx]) else float(fields["ngap"][idx]), None,
                   0.0, bool(ok["gaps"][idx])),
        JointCheck("short-weaker", 1.0, None if not np.isfinite(fields["drop"][idx]) else float(fields["drop"][idx]),
                   None, tol["edge"].total_rel, bool(ok["short-weaker"][idx])),
    )
    if "lambda" in ok:
        lr = scene.joint.lambda_range_um
        checks += (JointCheck("lambda", 0.5 * (lr[0] + lr[1]), None if not np.isfinite(lam) else float(lam), None,
                              None, bool(ok["lambda"][idx]), "µm"),)
    claims = _claims(gaps[p, s, k, ci, cj], f"D {fine.Dc[ci]:g} x H {fine.Hc[cj]:g} mm")
    return JointPoint(float(Df[fi]), float(Hf[fj]), pols[p], supports[s], drives[k],
                      None if not np.isfinite(lam) else float(lam), float(F_f[p, fi, fj]), float(F0_f[p, fi, fj]),
                      checks, claims)


def _freq_check(name, m: Measurement, pred, tol_rel, ok) -> JointCheck:
    pred = float(pred)
    if not np.isfinite(pred):
        return JointCheck(name, m.value, None, None, tol_rel, False, "Hz")
    return JointCheck(name, m.value, pred, pred / m.value - 1, tol_rel, bool(ok), "Hz")


def _flex_claims(scene, magnets: JointMagnets, best: JointPoint, Dc, Hc, H_short) -> tuple:
    """The paper's FEM frequencies against the grid's magnets nearest the best point (its support, or the
    first for rigid-magnet hypotheses): "agrees with the paper's FEM?", within 3 %."""
    from .. import paper

    D = float(Dc[np.abs(Dc - best.D_mm).argmin()])
    H = float(Hc[np.abs(np.log(Hc / best.H_mm)).argmin()])
    sup = best.support or scene.joint.supports[0]
    out = []
    for name, h, claim in ((f"tall f_flex1 (D {D:g} x H {H:g} mm, {sup})", H, paper.TALL_FLEX1_HZ),
                           (f"short f_flex1 (D {D:g} x H {H_short:g} mm, {sup})", H_short, paper.SHORT_FLEX1_HZ)):
        f1 = float(magnets.get(D, h, sup).f_flex1_Hz)
        r = f1 / claim - 1
        out.append(JointCheck(name, claim, f1, r, 0.03, abs(r) <= 0.03, "Hz"))
    return tuple(out)


def _claims(gaps, where: str) -> tuple:
    """The paper's fitted-model gaps against the model's closed stop bands at the grid point ``where`` (the one
    nearest the best point: the gaps are computed exactly there, not interpolated)."""
    from .. import paper

    out = []
    gaps = gaps if isinstance(gaps, tuple) else ()
    for lo, hi in paper.FITTED_MODEL_GAPS_HZ:
        c = 0.5 * (lo + hi)
        near = min(gaps, key=lambda g: abs(0.5 * (g[0] + g[1]) - c), default=None)
        if near is None:
            out.append(JointCheck(f"gap [{lo:g}, {hi:g}] Hz ({where})", hi, None, None, None, False, "Hz"))
            continue
        r = max(abs(near[1] / hi - 1), 0.0 if lo == 0 else abs(near[0] / lo - 1))
        out.append(JointCheck(f"gap [{lo:g}, {hi:g}] Hz ({where})", hi, float(near[1]), r, 0.03, r <= 0.03, "Hz"))
    return tuple(out)


def _factories_at(scene, name, b: JointPoint, forces, magnets, Dc, Hc, H_short) -> tuple:
    """(tall, short): the ModelFactory of hypothesis ``name``'s tall and 4 mm magnets at the grid point nearest
    ``b`` (its polarity and support), at their forces there."""
    D = float(Dc[np.abs(Dc - b.D_mm).argmin()])
    H = float(Hc[np.abs(np.log(Hc / b.H_mm)).argmin()])
    _, shear, fem = JOINT_HYPOTHESES[name]
    F, F0, _, _ = (float(x) for x in forces.at(b.polarity, D, H))
    Fs, F0s, _, _ = (float(x) for x in forces.at(b.polarity, D, H_short))
    loss = scene.hypotheses.magnet_loss_factor
    return (ModelFactory(scene, shear, F, F0, magnets.get(D, H, b.support) if fem else None, loss),
            ModelFactory(scene, shear, Fs, F0s, magnets.get(D, H_short, b.support) if fem else None, loss))


def _models_at(scene, ctx, name, b: JointPoint, forces, magnets, Dc, Hc, H_short):
    """(tall, short, λ) of hypothesis ``name`` at the grid point nearest ``b`` (:func:`_factories_at`), λ fitted
    to the edge (rough contact), or None when no λ reaches the edge there."""
    fac, short = _factories_at(scene, name, b, forces, magnets, Dc, Hc, H_short)
    shear = fac.shear
    lam = fit_lambda_um(fac, ctx.measured["edge"].value, b.drive_kind, ctx) if shear == "rough" else None
    if shear == "rough" and lam is None:
        return None
    return fac, short, lam


#: The windows (relative half-widths around the measured dip) the finite chains' dip is read in.
DIP_WINDOWS = (0.10, 0.15, 0.20)


@dataclass(frozen=True)
class ChainDip:
    """The dip read on a finite chain (the deepest minimum within ``window_rel`` of the measured one) [Hz]."""

    beads: int
    window_rel: float
    f_Hz: float | None


def _chain_dips(scene, ctx, r, forces, magnets, Dc, Hc, H_short) -> tuple:
    """The 5- and 15-bead chains' dip readings at the hypothesis's closest point, per window: reported beside the
    lattice's ZGV (how the paper compared the dip), not judged — a finite chain's reading moves with its window."""
    from .explanations import _chain_dip_Hz

    b = r.best
    at = _models_at(scene, ctx, r.name, b, forces, magnets, Dc, Hc, H_short)
    if at is None:
        return ()
    fac, _, lam = at
    cell = fac.cell(lam)
    obs = Observable("dip", "dip", value_Hz=ctx.measured["dip"].value, beads=(5, 15), drive="x", velocity="x")
    out = []
    for n in (5, 15):
        for w in DIP_WINDOWS:
            c = replace(ctx, settings=replace(ctx.settings, window_rel=w))
            out.append(ChainDip(n, w, _chain_dip_Hz(cell, n, obs, b.drive_kind, c)))
    return tuple(out)


#: The chain's loss factor swept at each hypothesis's closest point, relative to the scene's: no measurement
#: fixes it (the paper gives none), so the answer must not depend on it.
LOSS_FACTORS_REL = (0.5, 1.0, 2.0)


@dataclass(frozen=True)
class LossPoint:
    """A hypothesis's closest point (at its nearest grid point, drive and support) at one chain loss factor."""

    loss_factor: float
    lambda_um: float | None
    edge_Hz: float | None
    zgv_Hz: float | None
    n_gaps: int | None
    short_drop_rel: float | None
    failing: tuple  # the measurements (of edge, dip, gaps, short-weaker, lambda) failing there


def _loss_sweep(scene, ctx, tol, r, forces, magnets, Dc, Hc, H_short) -> tuple:
    """:class:`LossPoint` per loss factor of :data:`LOSS_FACTORS_REL` at the grid point nearest ``r.best``: λ
    is fitted anew at each (the edge's resonance widens with the loss), the gaps narrower than twice the loss
    are not counted (a damped spectrum hides them)."""
    b = r.best
    # one pair of factories: the cells do not depend on the loss, the readings are remembered per context
    fac, short = _factories_at(scene, r.name, b, forces, magnets, Dc, Hc, H_short)
    nan = lambda x: np.nan if x is None else x
    out = []
    for f in LOSS_FACTORS_REL:
        c = replace(ctx, chain_loss=ctx.chain_loss * f)
        lam, edge, zgv, n, _, drop = _point_features(fac, short, b.drive_kind, c, {})
        checks = _model_checks(c, tol, scene.joint.lambda_range_um, fac.shear, nan(edge), nan(zgv), nan(n),
                               nan(drop), nan(lam))
        out.append(LossPoint(c.chain_loss, lam, edge, zgv, n, drop, tuple(k for k, v in checks.items() if not v)))
    return tuple(out)


_DISCRIMINATORS = {"15-bead edge": "the 15-bead chain's first resonance (x drive, x velocity)",
                   "short-magnet edge": "the 5-bead chain's first resonance on the 4 mm magnets",
                   "edge at F / 2": "the 5-bead edge with the bead-magnet force halved (a spacer on the magnets)"}


def _discriminating_values(scene, ctx, name, b: JointPoint, forces, magnets, Dc, Hc, H_short) -> tuple:
    """({discriminator: predicted Hz or None}, the 5-bead edge there [Hz] or None, λ / F or None) of hypothesis
    ``name`` at the grid point nearest ``b``; (None, None, None) when no λ reaches the edge there."""
    at = _models_at(scene, ctx, name, b, forces, magnets, Dc, Hc, H_short)
    if at is None:
        return None, None, None
    fac, short, lam = at
    half = replace(fac, F_N=0.5 * fac.F_N)
    return ({"15-bead edge": chain_first_resonance_Hz(fac.cell(lam), 15, replace(_EDGE, beads=(15,)), b.drive_kind,
                                                      ctx),
             "short-magnet edge": chain_first_resonance_Hz(short.cell(lam), 5, _EDGE, b.drive_kind, ctx),
             "edge at F / 2": chain_first_resonance_Hz(half.cell(lam), 5, _EDGE, b.drive_kind, ctx)},
            fac.first_resonance_Hz(lam, _EDGE.beads[0], _EDGE, b.drive_kind, ctx), None if lam is None else lam / fac.F_N)


def _over_region(scene, ctx, r, mask, best: JointPoint, forces, magnets, Dc, Hc, H_short, fine) -> tuple:
    """({discriminator: its values on the fine points of ``mask``, NaN where not predicted}, {discriminator: its
    value at ``best``}): each solved exactly at the grid points around the region (the corners of its fine
    points, in its variants) and interpolated between them as the edge is, in the logs. Across a cell where its
    ratio to the 5-bead edge (smooth while one mode family is the first resonance: the region follows the edge)
    or, for rough contact, the fitted λ / F changes by more than :data:`JUMP_RATIO`, it jumps (another mode
    becomes the first resonance, λ changes branch) and no interpolation follows: those points are not
    predicted."""
    js = scene.joint
    shape = mask.shape[:3] + (Dc.size, Hc.size)
    vals = {k: np.full(shape, np.nan) for k in _DISCRIMINATORS}
    jump, edge5 = np.full(shape, np.nan), np.full(shape, np.nan)
    for p, s, k, a, c in fine.corners(mask):
        q = replace(best, D_mm=float(Dc[a]), H_mm=float(Hc[c]), polarity=js.polarities[p], support=r.supports[s],
                    drive_kind=js.drive_kinds[k])
        v, e5, lf = _discriminating_values(scene, ctx, r.name, q, forces, magnets, Dc, Hc, H_short)
        for key in _DISCRIMINATORS:
            vals[key][p, s, k, a, c] = np.nan if v is None or v[key] is None else v[key]
        edge5[p, s, k, a, c] = np.nan if e5 is None else e5
        jump[p, s, k, a, c] = np.nan if lf is None else lf
    rough = JOINT_HYPOTHESES[r.name][1] == "rough"
    at = (js.polarities.index(best.polarity), r.supports.index(best.support), js.drive_kinds.index(best.drive_kind),
          int(np.abs(fine.Df - best.D_mm).argmin()), int(np.abs(np.log(fine.Hf / best.H_mm)).argmin()))
    on, at_best = {}, {}
    for key, v in vals.items():
        f = fine.positive(v, jump=v / edge5, max_ratio=JUMP_RATIO)
        if rough:
            f[fine.cell_ratio(jump) > JUMP_RATIO] = np.nan
        on[key] = f[mask]
        at_best[key] = None if not np.isfinite(f[at]) else float(f[at])
    return on, at_best


def _discriminated(regions) -> list:
    """[(region, its best point, its mask or None)] whose predictions the discriminators compare: the consistent
    hypotheses; if fewer than two are, those that meet every measurement but the forces (their best point and
    region without them); else every judged one, at the grid point nearest its best point (no mask)."""
    judged = [r for r in regions if r.judged and r.best is not None]
    chosen = [(r, r.best, r.region) for r in judged if r.consistent]
    if len(chosen) < 2:  # those that meet everything but the forces, at their best point without them
        chosen = [(r, r.without_forces.best, r.without_forces.mask) for r in judged
                  if r.without_forces is not None and r.without_forces.any]
    if len(chosen) < 2:
        chosen = [(r, r.best, None) for r in judged]
    return chosen


def _discriminated_values(scene, ctx, r, b, mask, forces, magnets, Dc, Hc, H_short, fine) -> tuple:
    """(predictions over the region by discriminator, predictions at the best point or None) of one
    :func:`_discriminated` entry (:func:`_over_region`; with no mask, at the grid point nearest ``b``)."""
    if mask is None:
        return {}, _discriminating_values(scene, ctx, r.name, b, forces, magnets, Dc, Hc, H_short)[0]
    return _over_region(scene, ctx, r, mask, b, forces, magnets, Dc, Hc, H_short, fine)


def _discriminators(tol, chosen: list, values: list) -> list:
    """The 15-bead edge, the short magnets' 5-bead edge and the edge at half the bead-magnet force, each
    :func:`_discriminated` hypothesis (``chosen``) at its best point and over its region (``values``: their
    :func:`_discriminated_values`)."""
    rows = {k: [] for k in _DISCRIMINATORS}
    ranges = {k: [] for k in _DISCRIMINATORS}
    for r, (on, at_best) in zip(chosen, values):
        if at_best is None:
            continue
        for k in _DISCRIMINATORS:
            rows[k].append((r.name, at_best[k]))
            if k in on:
                vals = on[k][np.isfinite(on[k])]
                lo, hi = (float(vals.min()), float(vals.max())) if vals.size else (None, None)
                ranges[k].append((r.name, lo, hi, int(vals.size), int(on[k].size)))
    return [Discriminator(k, _DISCRIMINATORS[k], tuple(v), tol["edge"].total_rel, tuple(ranges[k]))
            for k, v in rows.items() if v]


#: The classes a cached :class:`JointResult` is rebuilt with (:func:`femgran._codec.memoized`: its record may
#: name no other).
JOINT_RESULT_TYPES = (JointResult, HypothesisRegion, Region, JointPoint, JointCheck, Discriminator, ChainDip, LossPoint,
                      Tolerance, ForceGrid, JointSettings, Measurement, ModelClaim)
