"""The study's hypothesis test: H0–H3 (:mod:`femgran.study.explanations`) on the scene's magnets and sweep.

:func:`competing_explanations` builds each hypothesis's magnet models from the
scene (contact at each magnet's force; the FEM magnets of the D sweep for H1 and
H3), sweeps the unknowns (drive, support, force, D), fits and judges, and
returns a :class:`CompetingExplanations`: the verdicts, the calibrated sweep
magnets with their static and dynamic edges, and the finite-chain bias of the
paper's fitted rigid model.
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

__all__ = ["SweepMagnet", "ChainBias", "Showcase", "CompetingExplanations", "competing_explanations"]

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


def competing_explanations(scene: Scene, magnets: list, solved, cache=None,
                           progress=lambda msg: None) -> CompetingExplanations:
    """H0–H3 fitted and judged over every variant of the scene's unknowns (DESIGN §6)."""
    hs = scene.hypotheses
    obs = scene.observed
    ctx = Context(scene.study.f_range_Hz, scene.chain.loss_factor,
                  ExtractorSettings(prominence_dB=hs.prominence_dB, depth_dB=hs.depth_dB), nk=scene.study.nk)
    edge_obs = fit_target(obs, ctx)
    entries = {m.name: m for m in scene.magnets}
    nominal = {mr.name: mr for mr in magnets}
    pull_cache, hertz_memo = {}, {}

    def hertz_edge(material, F):
        """H0's k = 0 edge for a magnet material at F (the weaker-than-Hertz reference), once per (material, F)."""
        key = (material, F)
        if key not in hertz_memo:
            hertz_memo[key] = k0_edge_Hz(bead_chain_cell(_setup(scene, material, F)))
        return hertz_memo[key]

    def pull(name, D_mm, H_mm):
        key = (name, round(D_mm, 9), round(H_mm, 9))
        if key not in pull_cache:
            m = entries[name]
            pull_cache[key] = magnet_force(D_mm, H_mm, m.Br_T, scene.beads.diameter_mm, level=MAP_FORCE_LEVEL,
                                           cache=cache).F_N
        return pull_cache[key]

    def F_of(name, force: ForceChoice, D_mm=None, H_mm=None):
        m = entries[name]
        if force.kind == "scene":
            nom = nominal.get(name)
            return force_of(scene, m, None if nom is None else (nom.array or nom.force))
        if force.kind == "magnetic":
            return pull(name, D_mm or m.diameter_mm, H_mm or m.height_mm)
        return force.F_N

    # the sweep magnets, by (name, D, support)
    sweep = {}
    for m in scene.magnets:
        for support in hs.supports:
            for D in hs.diameters_mm:
                sol = solved.sweep(m.name, D, support)
                if sol is not None:
                    sweep[(m.name, D, support)] = sol
    sweep_rows = []
    for (name, D, support), sol in sweep.items():
        s = _setup(scene, entries[name].material, F_of(name, SCENE_FORCE))
        contact = ContactStiffness(s.Kt_N, s.Kt_S, s.Kt_T)
        static = k0_edge_Hz(bead_chain_cell(chain_on_magnet(s, contact, sol.compliance)[1]))
        dyn = k0_edge_Hz(coupled_cell(s, sol.reduced))
        cal = entries[name].paper_f_flex1_Hz if entries[name].sweep_height == "calibrated" else None
        sweep_rows.append(SweepMagnet(name, D, support, sol.spec.height * 1e3, sol.f_flex1_Hz, cal, static, dyn,
                                      pull(name, D, sol.spec.height * 1e3) if hs.magnetic_force else None, sol))

    def rigid_models(force, shear="hertz", lam_um=3.0, only=None):
        out = {}
        for name, m in entries.items():
            if only is not None and name != only:
                continue
            F = F_of(name, force)
            out[name] = MagnetModel(name, bead_chain_cell(_setup(scene, m.material, F, shear, lam_um)),
                                    hertz_edge(m.material, F))
        return out

    def fem_models(force, D, support, shear="hertz", lam_um=3.0, only=None):
        out = {}
        for name, m in entries.items():
            if only is not None and name != only:
                continue
            sol = sweep[(name, D, support)]
            F = F_of(name, force, D, sol.spec.height * 1e3)
            s = _setup(scene, m.material, F, shear, lam_um)
            out[name] = MagnetModel(name, coupled_cell(s, sol.reduced, hs.magnet_loss_factor),
                                    hertz_edge(m.material, F))
        return out

    lam_range = hs.lambda_range_um
    verdicts = []
    progress("hypotheses: H0 (Hertz, rigid magnets)")
    fits = []
    for force in _forces(scene):
        for dk in hs.drive_kinds:
            checks = predict(obs, rigid_models(force), dk, ctx)
            fits.append(VariantFit(Variant(dk, force), None, True, checks, all_consistent(checks)))
    verdicts.append(verdict_of("H0", None, None, fits))

    progress("hypotheses: H2 (rough contact, rigid magnets; lambda fitted)")
    fits = [fit_continuous(edge_obs, lambda lam, only=None, f=force: rigid_models(f, "rough", lam, only), obs, dk, ctx,
                           LAMBDA_BRACKET_UM, lam_range, Variant(dk, force))
            for force in _forces(scene) for dk in hs.drive_kinds]
    verdicts.append(verdict_of("H2", "lambda_um", lam_range, fits))

    D_grid = np.array(hs.diameters_mm)
    have_fem = all((n, D, sup) in sweep for n in entries for D in hs.diameters_mm for sup in hs.supports)
    if have_fem:
        progress("hypotheses: H1 (magnet compliance, dynamic; D fitted)")
        fits = []
        for support in hs.supports:
            for force in _forces(scene):
                for dk in hs.drive_kinds:
                    at = [predict(obs, fem_models(force, D, support), dk, ctx) for D in hs.diameters_mm]
                    fits.append(fit_on_grid(edge_obs, D_grid, at, (D_grid[0], D_grid[-1]),
                                            Variant(dk, force, support)))
        verdicts.insert(1, verdict_of("H1", "D_mm", (float(D_grid[0]), float(D_grid[-1])), fits))
        progress("hypotheses: H3 (rough contact on the FEM magnet; lambda fitted, D swept)")
        D_near = sorted(hs.diameters_mm, key=lambda d: abs(d - entries[edge_obs.magnet].diameter_mm))
        fits = [fit_continuous(edge_obs, lambda lam, only=None, f=force, d=D, s=support:
                               fem_models(f, d, s, "rough", lam, only),
                               obs, dk, ctx, LAMBDA_BRACKET_UM, lam_range, Variant(dk, force, support, D))
                for D in D_near for support in hs.supports for force in _forces(scene)
                for dk in hs.drive_kinds]
        verdicts.append(verdict_of("H3", "lambda_um", lam_range, fits))
    # H1 with the magnets each convention of the paper's FEM implies (no free parameter left)
    for variant, cs in solved.conventions().items():
        conv = cs.convention
        title = f"H1 with the magnets the paper's FEM implies if it modelled '{variant}'"
        if cs.tall is None or cs.short is None:
            fits = [VariantFit(Variant(hs.drive_kinds[0], SCENE_FORCE), None, False, (), False, note=conv.note)]
        else:
            sols = {edge_obs.magnet: cs.tall}
            sols.update({n: cs.short for n in entries if n != edge_obs.magnet})
            fits = []
            for force in _forces(scene):
                for dk in hs.drive_kinds:
                    mm = {}
                    for name, m in entries.items():
                        sol = sols[name]
                        F = F_of(name, force, sol.spec.diameter * 1e3, sol.spec.height * 1e3)
                        mm[name] = MagnetModel(name, coupled_cell(_setup(scene, m.material, F), sol.reduced,
                                                                  hs.magnet_loss_factor),
                                               hertz_edge(m.material, F))
                    checks = predict(obs, mm, dk, ctx)
                    fits.append(VariantFit(Variant(dk, force, variant, conv.D * 1e3), None, True, checks,
                                           all_consistent(checks), note=conv.note))
        verdicts.append(HypothesisVerdict(f"H1/{variant}", title, None, None, tuple(fits)))
    # the finite-chain bias of the paper's own fitted rigid model
    bias = []
    tall = entries[edge_obs.magnet]
    base = _setup(scene, tall.material, F_of(tall.name, SCENE_FORCE))
    fitted = bead_chain_cell(base.with_substrate(Kt_S=fit_substrate_shear(edge_obs.value_Hz, base)))
    for n in sorted({n for o in obs for n in o.beads} | {edge_obs.beads[0]}):
        for dk in hs.drive_kinds:
            bias.append(ChainBias("rigid, K̃_S fitted to the lattice edge", n, dk,
                                  chain_first_resonance_Hz(fitted, n, edge_obs, dk, ctx), k0_edge_Hz(fitted)))
    # each hypothesis at its nominal fit, for the figure (H1: the swept D nearest its fitted one)
    shows = []
    f = np.linspace(*scene.study.f_range_Hz, 600)
    beads = sorted({n for o in obs for n in o.beads})
    for v in verdicts:
        nf = v.nominal
        var, p = nf.variant, nf.parameter
        if v.name == "H0":
            mm, label = rigid_models(var.force), "H0 Hertz, rigid"
        elif v.name == "H2" and p is not None:
            mm, label = rigid_models(var.force, "rough", p), f"H2 rough, λ = {p:.2f} µm"
        elif v.name == "H1" and p is not None:
            D = float(D_grid[np.argmin(np.abs(D_grid - p))])
            mm, label = fem_models(var.force, D, var.support), f"H1 FEM magnet, D = {D:g} mm (fit {p:.2f})"
        elif v.name == "H3" and p is not None:
            mm = fem_models(var.force, var.D_mm, var.support, "rough", p)
            label = f"H3 rough on FEM magnet, D = {var.D_mm:g} mm, λ = {p:.2f} µm"
        else:
            continue
        label += f" ({var.drive_kind} drive)"
        cell = mm[edge_obs.magnet].cell
        gaps = lattice_gaps(cell, ctx)
        sp = {n: finite_chain_spectrum(cell, n, f, drive=edge_obs.drive, loss_factor=ctx.chain_loss,
                                       planes=["sagittal"], drive_kind=var.drive_kind).velocity[edge_obs.velocity]
              for n in beads}
        shows.append(Showcase(v.name, label, gaps, f, sp))
    return CompetingExplanations(obs, tuple(verdicts), tuple(sweep_rows), tuple(bias), hs.magnet_loss_factor,
                                 tuple(shows))


def lattice_gaps(cell, ctx: Context) -> tuple:
    """The sagittal gaps below the scene's top frequency, as the gap-count observable reads them."""
    from ..lattice.features import lattice_features

    lf = lattice_features(cell, "sagittal", ctx.nk, f_max_Hz=ctx.f_range_Hz[1], min_width_rel=2 * ctx.chain_loss)
    return lf.gaps_Hz
