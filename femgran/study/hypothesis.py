"""The hypothesis numbers of DESIGN §6, as typed results: does magnet compliance explain the gap?

Per scene magnet and contact model (Hertz, rough, fitted): K̃_S of the contact,
K̃_S,eff in series with the FEM magnet's static compliance, the lower sagittal gap
edge on a rigid and on the FEM magnet, the two-level error of the latter; a
verdict; and the (D, H) map of the predicted edge and f_flex1.
:func:`femgran.cli.json_output.run` builds the ``femgran run --json`` object from these results.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import paper
from ..coupling import chain_on_magnet, coupled_cell
from ..fem.compliance import InterfaceCompliance
from ..fem.solution import MagnetSolution, two_level_error
from ..lattice import ChainSetup, ContactStiffness, fit_substrate_shear, lower_gap_edge_Hz, substrate_contact
from .explanations import k0_edge_Hz
from .forces import PaperMagnet, paper_magnet, paper_magnet_on_contour
from .plan import setup_for
from .scene import Scene

__all__ = ["CONTACT_MODELS", "ContactEdges", "MagnetHypothesis", "MapCheck", "HypothesisMap", "Hypothesis",
           "hypothesis", "contact_of"]

#: The contact models the study compares: Mindlin, rough contact (F / lambda), fitted to the measurement.
CONTACT_MODELS = ("hertz", "rough", "fitted")


@dataclass(frozen=True)
class ContactEdges:
    """One contact model on one magnet (SI; frequencies in Hz).

    ``edge_fem_error_rel``: two-level estimate of the FEM edge's discretisation error
    (None without a coarser solve).
    """

    model: str
    Kt_S_contact: float
    Kt_S_eff: float
    edge_rigid_Hz: float
    edge_fem_Hz: float
    edge_fem_error_rel: float | None


@dataclass(frozen=True)
class MagnetHypothesis:
    """The hypothesis numbers of one scene magnet."""

    name: str
    D_mm: float
    H_mm: float
    f_flex1_Hz: float
    f_flex1_error_rel: float | None
    paper_f_flex1_Hz: float | None
    C_lat_m_per_N: float
    C_lat_error_rel: float | None
    contacts: tuple[ContactEdges, ...]
    verdict: str
    explains: bool
    gap_edge_coupled_Hz: float | None = None
    F_N: float | None = None  # the bead-magnet force used [N]
    gap_edge_dynamic_Hz: float | None = None  # Hertz contact on the reduced magnet, the k = 0 edge: the verdict's
    F_magnetic_N: float | None = None  # the magnet's computed pull (None if not computed)
    F_magnetic_error_rel: float | None = None

    def contact(self, model: str) -> ContactEdges:
        """The numbers of one contact model (``hertz``, ``rough``, ``fitted``)."""
        for c in self.contacts:
            if c.model == model:
                return c
        raise KeyError(model)


@dataclass(frozen=True)
class MapCheck:
    """A scene magnet solved on the map's mesh against its default solve (relative differences)."""

    f_flex1_diff_rel: float
    gap_edge_diff_rel: float
    f_flex1_error_rel: float
    mesh_factor: float


@dataclass(frozen=True, eq=False)
class HypothesisMap:
    """Gap edge (Hertz contact on the FEM magnet, static) and f_flex1 over a (D, H) grid.

    ``f_flex1_Hz`` and ``gap_edge_Hz`` have shape (len(D_mm), len(H_mm)).
    """

    D_mm: np.ndarray
    H_mm: np.ndarray
    f_flex1_Hz: np.ndarray
    gap_edge_Hz: np.ndarray
    checks: dict
    contour_f_flex1_Hz: float


@dataclass(frozen=True, eq=False)
class Hypothesis:
    """The study's answer: per magnet, the contact models' edges and a verdict; the map."""

    measured_gap_edge_Hz: float
    fitted_Kt_S: float | None
    magnets: tuple[MagnetHypothesis, ...]
    map: HypothesisMap | None
    paper_magnet: PaperMagnet | None = None

    def magnet(self, name: str) -> MagnetHypothesis:
        """The numbers of the scene magnet called ``name``."""
        return next(m for m in self.magnets if m.name == name)


def contact_of(scene: Scene, material, F_N: float | None = None) -> ContactStiffness:
    """Hertz–Mindlin stiffnesses of the scene's bead on a flat of ``material`` at F (default [contacts] F_N)."""
    return substrate_contact("hertz", scene.contacts.F_N if F_N is None else F_N, 0.5e-3 * scene.beads.diameter_mm,
                             scene.beads.material, material)


def _edge_on(setup: ChainSetup, contact: ContactStiffness,
             compliance: InterfaceCompliance | None = None) -> tuple[float, float]:
    """(K̃_S,eff, lower gap edge) of a contact on a rigid magnet or in series with ``compliance`` (static)."""
    if compliance is None:
        return contact.shear, lower_gap_edge_Hz(setup.with_substrate(Kt_S=contact.shear, Kt_N=contact.normal,
                                                                     Kt_T=contact.torsion))
    eff, chain = chain_on_magnet(setup, contact, compliance)
    return eff.Kt_S_eff, lower_gap_edge_Hz(chain)


def _err(fine: float, coarse: MagnetSolution | None, value_of, factor: float) -> float | None:
    return None if coarse is None else two_level_error(fine, value_of(coarse), factor)


def magnet_hypothesis(scene: Scene, mr, coupled_edge_Hz: float | None = None) -> tuple[MagnetHypothesis, float]:
    """The hypothesis numbers of one :class:`~femgran.study.run.MagnetResult`, and its fitted K̃_S."""
    measured = scene.study.measured_gap_edge_Hz
    c = contact_of(scene, mr.entry.material, mr.F_N)
    s = mr.setup
    lam = scene.contacts.lambda_um * 1e-6
    fitted = fit_substrate_shear(measured, s.with_substrate(Kt_N=c.normal, Kt_T=c.torsion))
    shear = {"hertz": c.shear, "rough": substrate_contact("rough", mr.F_N, s.radius, scene.beads.material,
                                                          mr.entry.material, elastic_length=lam).shear,
             "fitted": fitted}
    fac = mr.error_factor
    contacts = []
    for model in CONTACT_MODELS:
        cm = ContactStiffness(c.normal, shear[model], c.torsion)
        _, rigid = _edge_on(s, cm)
        keff, fem = _edge_on(s, cm, mr.solution.compliance)
        err = _err(fem, mr.coarse, lambda sol: _edge_on(s, cm, sol.compliance)[1], fac)
        contacts.append(ContactEdges(model, shear[model], keff, rigid, fem, err))
    sol = mr.solution
    hertz = contacts[0]
    dynamic = None
    if sol.reduced is not None:
        dynamic = k0_edge_Hz(coupled_cell(s.with_substrate(Kt_S=c.shear, Kt_N=c.normal, Kt_T=c.torsion),
                                          sol.reduced))
    verdict, explains = _verdict(mr, sol.f_flex1_Hz, hertz, dynamic, measured, scene.study.verdict_tolerance)
    return MagnetHypothesis(
        name=mr.name, D_mm=mr.entry.diameter_mm, H_mm=mr.entry.height_mm, f_flex1_Hz=sol.f_flex1_Hz,
        f_flex1_error_rel=mr.f_flex1_error_rel, paper_f_flex1_Hz=mr.entry.paper_f_flex1_Hz,
        C_lat_m_per_N=sol.lateral_compliance,
        C_lat_error_rel=_err(sol.lateral_compliance, mr.coarse, lambda x: x.lateral_compliance, fac),
        contacts=tuple(contacts), verdict=verdict, explains=explains, gap_edge_coupled_Hz=coupled_edge_Hz,
        F_N=mr.F_N, gap_edge_dynamic_Hz=dynamic, F_magnetic_N=None if mr.force is None else mr.force.F_N,
        F_magnetic_error_rel=None if mr.force is None else mr.force.F_error_estimate_rel,
    ), fitted


def hypothesis(scene: Scene, magnets: list, solved, coupled_edges: dict | None = None,
               cache=None) -> Hypothesis:
    """DESIGN §6 for every scene magnet, the (D, H) map (FEM solutions from ``solved``, a :class:`~femgran.study.plan.Solutions`), and
    the magnet size with both the paper's f_flex1 and its force (forces cached in ``cache``)."""
    coupled_edges = coupled_edges or {}
    recs, fitted = [], None
    for mr in magnets:
        rec, f = magnet_hypothesis(scene, mr, coupled_edges.get(mr.name))
        recs.append(rec)
        fitted = f if fitted is None else fitted
    hmap = _map(scene, solved, magnets)
    if hmap is not None:
        pm = paper_magnet(hmap, scene, cache, f_target_Hz=hmap.contour_f_flex1_Hz)
    else:  # the contour f_flex1 = 3.4 kHz is the D sweep's calibrated tall magnets (first support), exactly
        pm = _paper_magnet_from_sweep(scene, solved, cache)
    return Hypothesis(scene.study.measured_gap_edge_Hz, fitted, tuple(recs), hmap, pm)


def _paper_magnet_from_sweep(scene: Scene, solved, cache) -> PaperMagnet | None:
    cal = [m for m in scene.magnets if m.sweep_height == "calibrated"]
    if not cal or not scene.hypotheses.supports:
        return None
    m, support = cal[0], scene.hypotheses.supports[0]
    sols = [solved.sweep(m.name, D, support) for D in scene.hypotheses.diameters_mm]
    pairs = [(s.spec.diameter * 1e3, s.spec.height * 1e3) for s in sols if s is not None]
    if not pairs:
        return None
    return paper_magnet_on_contour([d for d, _ in pairs], [h for _, h in pairs], scene, cache,
                                   f_target_Hz=m.paper_f_flex1_Hz)


def _verdict(mr, f_flex1_Hz: float, hertz: ContactEdges, dynamic_Hz: float | None, measured: float,
             tol: float) -> tuple[str, bool]:
    """The per-magnet verdict: from the dynamic edge (the static one is a diagnostic, DESIGN §6)."""
    e_static, e_rigid = hertz.edge_fem_Hz, hertz.edge_rigid_Hz
    drop = 1 - hertz.Kt_S_eff / hertz.Kt_S_contact
    e = dynamic_Hz if dynamic_Hz is not None else e_static
    dev = e / measured - 1
    explains = abs(dev) <= tol
    head = (f"Magnet {mr.name} (D = {mr.entry.diameter_mm:g} mm, H = {mr.entry.height_mm:g} mm, "
            f"f_flex1 = {f_flex1_Hz:.0f} Hz): with Hertz contact its compliance moves the predicted gap edge "
            f"from {e_rigid:.0f} Hz (rigid magnet) to ")
    if dynamic_Hz is not None:
        head += (f"{dynamic_Hz:.0f} Hz with the magnet's dynamics (the static compliance, a diagnostic "
                 f"only, would give {e_static:.0f} Hz and lowers K̃_S by {100 * drop:.1f} %): ")
    else:
        head += f"{e_static:.0f} Hz (static compliance: no reduced magnet to give the dynamic edge): "
    if explains:
        tail = (f"{100 * abs(dev):.1f} % from the measured {measured:.0f} Hz, within {100 * tol:g} % at this "
                "assumed D (the hypothesis test below sweeps it).")
    else:
        tail = (f"{100 * dev:+.1f} % from the measured {measured:.0f} Hz, outside {100 * tol:g} % at this "
                "assumed D (the hypothesis test below sweeps it).")
    return head + tail, explains


def _map(scene: Scene, solved, magnets: list) -> HypothesisMap | None:
    """Gap edge (Hertz contact on the FEM magnet, static) and f_flex1 over the (D, H) grid."""
    if not solved.has("map"):
        return None
    D = np.array(scene.map.diameters_mm)
    H = np.array(scene.map.heights_mm)
    f1 = np.empty((D.size, H.size))
    edge = np.empty_like(f1)
    mat = scene.magnets[0].material
    c = contact_of(scene, mat)
    s = setup_for(scene, mat)
    for i, d in enumerate(D):
        for j, h in enumerate(H):
            sol = solved.map_point(float(d), float(h))
            f1[i, j] = sol.f_flex1_Hz
            edge[i, j] = _edge_on(s, c, sol.compliance)[1]
    checks = {}
    for mr in magnets:
        chk = solved.map_check(mr.name)
        if chk is None:
            continue
        cc = contact_of(scene, mr.entry.material, mr.F_N)
        e_map = _edge_on(mr.setup, cc, chk.compliance)[1]
        e_def = _edge_on(mr.setup, cc, mr.solution.compliance)[1]
        # the map level against the default one; its error is that plus the default's own
        diff = abs(chk.f_flex1_Hz / mr.solution.f_flex1_Hz - 1)
        checks[mr.name] = MapCheck(diff, abs(e_map / e_def - 1), diff + (mr.f_flex1_error_rel or 0.0),
                                   scene.map.mesh_factor)
    contour = (magnets[0].entry.paper_f_flex1_Hz if magnets and magnets[0].entry.paper_f_flex1_Hz
               else paper.TALL_FLEX1_HZ)
    return HypothesisMap(D, H, f1, edge, checks, contour)
