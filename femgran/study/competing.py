"""The study's hypothesis test: H0–H3 (:mod:`femgran.study.explanations`) on the scene's magnets and sweep.

The single-unknown sweep, kept as a diagnostic beside the joint test (:mod:`femgran.study.joint`).
:class:`ExplanationModels` builds each hypothesis's magnet models from the scene (contact at each
magnet's force; the FEM magnets of the D sweep for H1 and H3); one function per hypothesis
(:func:`h0_hertz_rigid`, :func:`h1_compliance`, :func:`h2_rough_rigid`, :func:`h3_both`,
:func:`h1_conventions`) sweeps its unknowns (drive, support, force, D), fits and judges;
:func:`competing_explanations` runs them all and returns a :class:`CompetingExplanations`: the
verdicts, the calibrated sweep magnets with their static and dynamic edges, and the finite-chain
bias of the paper's fitted rigid model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..coupling import chain_on_magnet, coupled_cell
from ..lattice import ChainSetup, ContactStiffness, bead_chain_cell, finite_chain_spectrum, fit_substrate_shear
from ..lattice.features import ExtractorSettings
from .explanations import (
    SCENE_FORCE,
    Context,
    ForceChoice,
    HypothesisVerdict,
    MagnetModel,
    Variant,
    VariantFit,
    all_consistent,
    chain_first_resonance_Hz,
    fit_continuous,
    fit_on_grid,
    k0_edge_Hz,
    predict,
    verdict_of,
)
from .forces import MAP_FORCE_LEVEL, force_of, magnet_force
from .plan import setup_for
from .observables import Observable
from .scene import Scene

__all__ = ["explanation_result_types", "SweepMagnet", "ChainBias", "Showcase", "CompetingExplanations", "competing_explanations",
           "ExplanationModels", "sweep_magnets", "h0_hertz_rigid", "h1_compliance", "h2_rough_rigid", "h3_both",
           "h1_conventions", "chain_bias", "showcases"]

#: Where the rough contact's lambda is searched [µm] (wider than any plausible range).
LAMBDA_BRACKET_UM = (1e-3, 1e4)


@dataclass(frozen=True, eq=False)
class SweepMagnet:
    """One magnet of the D sweep: its calibrated height and its lower edge, static and dynamic (Hertz, scene F)."""

    magnet: str
    D_mm: float
    support: str
    H_mm: float
    f_flex1_Hz: float
    calibrated_to_Hz: float | None
    edge_static_Hz: float
    edge_dynamic_Hz: float
    F_magnetic_N: float | None
    solution: object


@dataclass(frozen=True)
class ChainBias:
    """A model's finite-chain lower edge (first resonance) against its infinite-lattice k = 0 edge."""

    model: str
    n_beads: int
    drive_kind: str
    chain_edge_Hz: float | None
    lattice_edge_Hz: float

    @property
    def bias_rel(self) -> float | None:
        """chain edge / lattice edge - 1 (None when the chain shows no resonance)."""
        return None if self.chain_edge_Hz is None else self.chain_edge_Hz / self.lattice_edge_Hz - 1


@dataclass(frozen=True, eq=False)
class Showcase:
    """One hypothesis at its nominal fit, for the figure: lattice gaps and chain spectra (x velocity) [Hz, m/s/N]."""

    hypothesis: str
    label: str
    gaps_Hz: tuple
    f_Hz: np.ndarray
    spectra: dict  # beads -> |v| of the last bead


@dataclass(frozen=True, eq=False)
class CompetingExplanations:
    """The hypothesis test's results."""

    observables: tuple
    verdicts: tuple
    sweep: tuple
    bias: tuple
    magnet_loss_factor: float
    showcases: tuple = ()

    def verdict(self, name: str) -> HypothesisVerdict:
        """The verdict of hypothesis ``name`` (``H0``, ``H1``, ..., ``H1/<convention>``)."""
        return next(v for v in self.verdicts if v.name == name)


def _setup(scene: Scene, material, F: float, shear: str = "hertz", lam_um: float | None = None) -> ChainSetup:
    """The scene's chain with an explicit bead–magnet contact (the hypotheses choose it, not [contacts])."""
    return setup_for(scene, material, F, shear_model=shear, lambda_um=lam_um)


def _forces(scene: Scene) -> tuple:
    """The force choices the scene's [hypotheses] sweeps: its own, each of ``forces_N``, the computed pull."""
    hs = scene.hypotheses
    return ((SCENE_FORCE,) + tuple(ForceChoice("given", float(F)) for F in hs.forces_N)
            + ((ForceChoice("magnetic"),) if hs.magnetic_force else ()))


def fit_target(observables, ctx: Context) -> Observable:
    """The observable every hypothesis is fitted to: the first ``gap_edge``, else a measured spectrum's first
    resonance (read by the extractor, on that spectrum's chain)."""
    from ..lattice.features import spectrum_features

    edge = next((o for o in observables if o.kind == "gap_edge"), None)
    if edge is not None:
        return edge
    sp = next(o for o in observables if o.kind == "spectrum")
    first = spectrum_features(np.asarray(sp.spectrum[0]), np.asarray(sp.spectrum[1]), ctx.settings).lower_edge_Hz
    if first is None:
        raise ValueError(f"observable {sp.name!r}: the measured spectrum {sp.file} shows no resonance to fit to")
    return Observable(f"{sp.name}:edge", "gap_edge", value_Hz=first, tolerance=sp.tolerance, magnet=sp.magnet,
                      beads=sp.beads, drive=sp.drive, velocity=sp.velocity)


class ExplanationModels:
    """The model factory of the single-unknown test: each hypothesis's magnet models from the scene.

    It holds what every hypothesis shares — the scene's magnets, the run's forces, the sweep's FEM
    magnets by (name, D, support) — and memoises the two things asked for repeatedly: the Hertzian
    rigid-magnet edge per (material, F) and the computed pull per magnet geometry.
    """

    def __init__(self, scene: Scene, magnets: list, solved, cache=None):
        self.scene = scene
        self.hs = scene.hypotheses
        self.entries = {m.name: m for m in scene.magnets}
        self.nominal = {mr.name: mr for mr in magnets}
        self.cache = cache
        self.sweep = {(m.name, D, support): sol for m in scene.magnets for support in self.hs.supports
                      for D in self.hs.diameters_mm
                      if (sol := solved.sweep(m.name, D, support)) is not None}
        self._pull, self._hertz = {}, {}

    @property
    def have_fem(self) -> bool:
        """Whether every magnet has a sweep solution at every swept D and support (H1 and H3 need them)."""
        return all((n, D, sup) in self.sweep for n in self.entries for D in self.hs.diameters_mm
                   for sup in self.hs.supports)

    def hertz_edge(self, material, F: float) -> float:
        """H0's k = 0 edge for a magnet material at F (the weaker-than-Hertz reference)."""
        key = (material, F)
        if key not in self._hertz:
            self._hertz[key] = k0_edge_Hz(bead_chain_cell(_setup(self.scene, material, F)))
        return self._hertz[key]

    def pull(self, name: str, D_mm: float, H_mm: float) -> float:
        """The computed pull of magnet ``name`` at (D, H) on its bead [N] (the map's force level)."""
        key = (name, round(D_mm, 9), round(H_mm, 9))
        if key not in self._pull:
            m = self.entries[name]
            self._pull[key] = magnet_force(D_mm, H_mm, m.Br_T, self.scene.beads.diameter_mm, level=MAP_FORCE_LEVEL,
                                           cache=self.cache).F_N
        return self._pull[key]

    def force(self, name: str, force: ForceChoice, D_mm=None, H_mm=None) -> float:
        """The bead-magnet force [N] of magnet ``name`` under a force choice."""
        m = self.entries[name]
        if force.kind == "scene":
            nom = self.nominal.get(name)
            return force_of(self.scene, m, None if nom is None else (nom.array or nom.force))
        if force.kind == "magnetic":
            return self.pull(name, D_mm or m.diameter_mm, H_mm or m.height_mm)
        return force.F_N

    def rigid(self, force: ForceChoice, shear="hertz", lam_um=3.0, only=None) -> dict:
        """{name: MagnetModel} on rigid magnets (``only``: that magnet alone)."""
        out = {}
        for name, m in self.entries.items():
            if only is not None and name != only:
                continue
            F = self.force(name, force)
            out[name] = MagnetModel(name, bead_chain_cell(_setup(self.scene, m.material, F, shear, lam_um)),
                                    self.hertz_edge(m.material, F))
        return out

    def fem(self, force: ForceChoice, D, support, shear="hertz", lam_um=3.0, only=None) -> dict:
        """{name: MagnetModel} on the sweep's FEM magnets at (D, support)."""
        out = {}
        for name, m in self.entries.items():
            if only is not None and name != only:
                continue
            sol = self.sweep[(name, D, support)]
            F = self.force(name, force, D, sol.spec.height * 1e3)
            s = _setup(self.scene, m.material, F, shear, lam_um)
            out[name] = MagnetModel(name, coupled_cell(s, sol.reduced, self.hs.magnet_loss_factor),
                                    self.hertz_edge(m.material, F))
        return out

    def on(self, sols: dict, force: ForceChoice) -> dict:
        """{name: MagnetModel} of Hertz contact on given solutions per magnet (a convention's magnets)."""
        out = {}
        for name, m in self.entries.items():
            sol = sols[name]
            F = self.force(name, force, sol.spec.diameter * 1e3, sol.spec.height * 1e3)
            out[name] = MagnetModel(name, coupled_cell(_setup(self.scene, m.material, F), sol.reduced,
                                                       self.hs.magnet_loss_factor), self.hertz_edge(m.material, F))
        return out


def _context(scene: Scene) -> Context:
    hs = scene.hypotheses
    return Context(scene.study.f_range_Hz, scene.chain.loss_factor,
                   ExtractorSettings(prominence_dB=hs.prominence_dB, depth_dB=hs.depth_dB), nk=scene.study.nk)


def sweep_magnets(models: ExplanationModels) -> list:
    """The sweep's magnets with their static and dynamic edges (Hertz contact at the scene's force)."""
    rows = []
    for (name, D, support), sol in models.sweep.items():
        entry = models.entries[name]
        s = _setup(models.scene, entry.material, models.force(name, SCENE_FORCE))
        contact = ContactStiffness(s.Kt_N, s.Kt_S, s.Kt_T)
        static = k0_edge_Hz(bead_chain_cell(chain_on_magnet(s, contact, sol.compliance)[1]))
        dyn = k0_edge_Hz(coupled_cell(s, sol.reduced))
        cal = entry.paper_f_flex1_Hz if entry.sweep_height == "calibrated" else None
        rows.append(SweepMagnet(name, D, support, sol.spec.height * 1e3, sol.f_flex1_Hz, cal, static, dyn,
                                models.pull(name, D, sol.spec.height * 1e3) if models.hs.magnetic_force else None,
                                sol))
    return rows


def h0_hertz_rigid(models: ExplanationModels, obs, ctx: Context) -> HypothesisVerdict:
    """H0: Hertz contact on rigid magnets, no free parameter; every force and drive."""
    fits = []
    for force in _forces(models.scene):
        for dk in models.hs.drive_kinds:
            checks = predict(obs, models.rigid(force), dk, ctx)
            fits.append(VariantFit(Variant(dk, force), None, True, checks, all_consistent(checks)))
    return verdict_of("H0", None, None, fits)


def h2_rough_rigid(models: ExplanationModels, obs, edge_obs, ctx: Context) -> HypothesisVerdict:
    """H2: rough contact on rigid magnets, λ fitted to the edge under every force and drive."""
    lam_range = models.hs.lambda_range_um
    fits = [fit_continuous(edge_obs, lambda lam, only=None, f=force: models.rigid(f, "rough", lam, only), obs, dk,
                           ctx, LAMBDA_BRACKET_UM, lam_range, Variant(dk, force))
            for force in _forces(models.scene) for dk in models.hs.drive_kinds]
    return verdict_of("H2", "lambda_um", lam_range, fits)


def h1_compliance(models: ExplanationModels, obs, edge_obs, ctx: Context) -> HypothesisVerdict:
    """H1: Hertz contact on the FEM magnets, D fitted on the sweep's grid under every support, force, drive."""
    hs = models.hs
    D_grid = np.array(hs.diameters_mm)
    fits = []
    for support in hs.supports:
        for force in _forces(models.scene):
            for dk in hs.drive_kinds:
                at = [predict(obs, models.fem(force, D, support), dk, ctx) for D in hs.diameters_mm]
                fits.append(fit_on_grid(edge_obs, D_grid, at, (D_grid[0], D_grid[-1]), Variant(dk, force, support)))
    return verdict_of("H1", "D_mm", (float(D_grid[0]), float(D_grid[-1])), fits)


def h3_both(models: ExplanationModels, obs, edge_obs, ctx: Context) -> HypothesisVerdict:
    """H3: rough contact on the FEM magnets, λ fitted, D swept (nearest the scene's first)."""
    hs = models.hs
    D_near = sorted(hs.diameters_mm, key=lambda d: abs(d - models.entries[edge_obs.magnet].diameter_mm))
    fits = [fit_continuous(edge_obs, lambda lam, only=None, f=force, d=D, s=support:
                           models.fem(f, d, s, "rough", lam, only),
                           obs, dk, ctx, LAMBDA_BRACKET_UM, hs.lambda_range_um, Variant(dk, force, support, D))
            for D in D_near for support in hs.supports for force in _forces(models.scene) for dk in hs.drive_kinds]
    return verdict_of("H3", "lambda_um", hs.lambda_range_um, fits)


def h1_conventions(models: ExplanationModels, obs, edge_obs, ctx: Context, solved) -> list:
    """H1 with the magnets each convention of the paper's FEM implies (no free parameter left)."""
    hs = models.hs
    out = []
    for variant, cs in solved.conventions().items():
        conv = cs.convention
        title = f"H1 with the magnets the paper's FEM implies if it modelled '{variant}'"
        if cs.tall is None or cs.short is None:
            fits = [VariantFit(Variant(hs.drive_kinds[0], SCENE_FORCE), None, False, (), False, note=conv.note)]
        else:
            sols = {n: (cs.tall if n == edge_obs.magnet else cs.short) for n in models.entries}
            fits = []
            for force in _forces(models.scene):
                for dk in hs.drive_kinds:
                    checks = predict(obs, models.on(sols, force), dk, ctx)
                    fits.append(VariantFit(Variant(dk, force, variant, conv.D * 1e3), None, True, checks,
                                           all_consistent(checks), note=conv.note))
        out.append(HypothesisVerdict(f"H1/{variant}", title, None, None, tuple(fits)))
    return out


def chain_bias(models: ExplanationModels, obs, edge_obs, ctx: Context) -> list:
    """The finite-chain bias of the paper's own fitted rigid model, per chain and drive."""
    tall = models.entries[edge_obs.magnet]
    base = _setup(models.scene, tall.material, models.force(tall.name, SCENE_FORCE))
    fitted = bead_chain_cell(base.with_substrate(Kt_S=fit_substrate_shear(edge_obs.value_Hz, base)))
    out = []
    for n in sorted({n for o in obs for n in o.beads} | {edge_obs.beads[0]}):
        for dk in models.hs.drive_kinds:
            out.append(ChainBias("rigid, K̃_S fitted to the lattice edge", n, dk,
                                 chain_first_resonance_Hz(fitted, n, edge_obs, dk, ctx), k0_edge_Hz(fitted)))
    return out


def showcases(models: ExplanationModels, verdicts, obs, edge_obs, ctx: Context) -> list:
    """Each hypothesis at its nominal fit, for the figure (H1: the swept D nearest its fitted one)."""
    scene = models.scene
    D_grid = np.array(models.hs.diameters_mm)
    f = np.linspace(*scene.study.f_range_Hz, 600)
    beads = sorted({n for o in obs for n in o.beads})
    out = []
    for v in verdicts:
        nf = v.nominal
        var, p = nf.variant, nf.parameter
        if v.name == "H0":
            mm, label = models.rigid(var.force), "H0 Hertz, rigid"
        elif v.name == "H2" and p is not None:
            mm, label = models.rigid(var.force, "rough", p), f"H2 rough, λ = {p:.2f} µm"
        elif v.name == "H1" and p is not None:
            D = float(D_grid[np.argmin(np.abs(D_grid - p))])
            mm, label = models.fem(var.force, D, var.support), f"H1 FEM magnet at the swept D {D:g} mm nearest the edge fit's {p:.2f} mm"
        elif v.name == "H3" and p is not None:
            mm = models.fem(var.force, var.D_mm, var.support, "rough", p)
            label = f"H3 rough on FEM magnet, D = {var.D_mm:g} mm, λ = {p:.2f} µm"
        else:
            continue
        label += f" ({var.drive_kind} drive)"
        cell = mm[edge_obs.magnet].cell
        sp = {n: finite_chain_spectrum(cell, n, f, drive=edge_obs.drive, loss_factor=ctx.chain_loss,
                                       planes=["sagittal"], drive_kind=var.drive_kind).velocity[edge_obs.velocity]
              for n in beads}
        out.append(Showcase(v.name, label, lattice_gaps(cell, ctx), f, sp))
    return out


def competing_explanations(scene: Scene, magnets: list, solved, cache=None,
                           progress=lambda msg: None) -> CompetingExplanations:
    """H0–H3 fitted and judged over every variant of the scene's unknowns (DESIGN §6)."""
    obs = scene.observed
    ctx = _context(scene)
    edge_obs = fit_target(obs, ctx)
    models = ExplanationModels(scene, magnets, solved, cache)
    sweep_rows = sweep_magnets(models)
    progress("hypotheses: H0 (Hertz, rigid magnets)")
    verdicts = [h0_hertz_rigid(models, obs, ctx)]
    progress("hypotheses: H2 (rough contact, rigid magnets; lambda fitted)")
    verdicts.append(h2_rough_rigid(models, obs, edge_obs, ctx))
    if models.have_fem:
        progress("hypotheses: H1 (magnet compliance, dynamic; D fitted)")
        verdicts.insert(1, h1_compliance(models, obs, edge_obs, ctx))
        progress("hypotheses: H3 (rough contact on the FEM magnet; lambda fitted, D swept)")
        verdicts.append(h3_both(models, obs, edge_obs, ctx))
    verdicts += h1_conventions(models, obs, edge_obs, ctx, solved)
    bias = chain_bias(models, obs, edge_obs, ctx)
    shows = showcases(models, verdicts, obs, edge_obs, ctx)
    return CompetingExplanations(obs, tuple(verdicts), tuple(sweep_rows), tuple(bias),
                                 scene.hypotheses.magnet_loss_factor, tuple(shows))


def lattice_gaps(cell, ctx: Context) -> tuple:
    """The sagittal gaps below the scene's top frequency, as the gap-count observable reads them."""
    from ..lattice.features import lattice_features

    lf = lattice_features(cell, "sagittal", ctx.nk, f_max_Hz=ctx.f_range_Hz[1], min_width_rel=2 * ctx.chain_loss)
    return lf.gaps_Hz


def explanation_result_types() -> tuple:
    """The classes a cached :class:`CompetingExplanations` is rebuilt with (:func:`femgran._codec.memoized`: its
    record may name no other): its own, the verdicts' and the sweep magnets' solutions."""
    from ..fem.compliance import InterfaceCompliance
    from ..fem.magnet import MagnetSpec
    from ..fem.reduction import ReducedMagnet
    from ..fem.solution import MagnetSolution
    from ..materials import Material
    from .explanations import ObservableCheck

    return (CompetingExplanations, ChainBias, Showcase, SweepMagnet, HypothesisVerdict, Variant, VariantFit, ForceChoice,
            ObservableCheck, Observable, MagnetSolution, MagnetSpec, InterfaceCompliance, ReducedMagnet, Material)
