"""The planner and the study: from a scene, the minimal computations, run and collected.

:func:`plan_scene` turns a :class:`~femgran.scene.Scene` into a :class:`Plan`: the
finite-element jobs (each solved magnet, its coarser twin for the error estimate,
the points of the (D, H) map, extra table geometries), each named by the hash of
the inputs that define it and marked *reuse* when the user cache holds it, and the
lattice steps that follow. Nothing heavy is imported to plan: a rigid-substrate
scene never imports gmsh, scikit-fem or pyvista, and a one-plane scene solves only
that plane. Magnet modes are computed up to ``cutoff_factor`` times the highest
frequency the scene needs (its frequency range, or the top of the rigid chain's
bands for the coupled dispersion).

:func:`run_study` executes the plan (FEM jobs on local processes, cached as they
finish, so an interrupted run resumes) and returns a :class:`StudyResult`; the
hypothesis numbers of DESIGN §6 are in ``StudyResult.hypothesis``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .contact import ChainSetup, hertz_sphere_on_flat, paper_setup, rough_shear_stiffness
from .scene import Scene

__all__ = ["FemJob", "Plan", "plan_scene", "StudyResult", "run_study", "setup_for", "hypothesis_json"]


# ----------------------------------------------------------------------------- the plan


@dataclass(frozen=True)
class FemJob:
    """One finite-element solve of the plan.

    ``role`` is ``magnet`` (the solved magnet), ``error`` (the same magnet on a
    coarser mesh), ``map`` (a point of the (D, H) map), ``map-check`` (a scene
    magnet on the map's mesh, giving the map's error) or ``table`` (a table geometry).
    """

    role: str
    label: str
    spec: object  # MagnetSpec
    f_cutoff_Hz: float
    min_modes: int
    reduce: bool
    key: str
    cached: bool

    def describe(self) -> str:
        s = self.spec
        what = f"modes to {self.f_cutoff_Hz / 1e3:.1f} kHz" if self.f_cutoff_Hz > 0 else f"{self.min_modes} modes"
        return (f"{'reuse  ' if self.cached else 'compute'}  {self.role:<9} {self.label:<18} "
                f"D {s.diameter * 1e3:g} mm, H {s.height * 1e3:g} mm, h {s.cylinder().mesh_size * 1e3:.3g} mm, "
                f"{what}{', reduction' if self.reduce else ''}")


@dataclass(frozen=True)
class Plan:
    """The ordered work for a scene.

    Attributes
    ----------
    scene : Scene
    items : tuple of str
        The requested items with what they imply (``hypothesis`` implies the rest of DESIGN §6).
    fem_jobs : tuple of FemJob
    lattice_steps : tuple of str
        What runs on the lattice side after the FEM jobs, in order.
    f_cutoff_Hz : float
        Magnet modes are computed up to this frequency.
    planes : tuple of str
    """

    scene: Scene
    items: tuple
    fem_jobs: tuple
    lattice_steps: tuple
    f_cutoff_Hz: float
    planes: tuple

    @property
    def to_compute(self) -> list:
        """Distinct FEM solves not in the cache (a solve serving two roles counts once)."""
        seen, out = set(), []
        for j in self.fem_jobs:
            if not j.cached and j.key not in seen:
                seen.add(j.key)
                out.append(j)
        return out

    @property
    def n_solves(self) -> int:
        """Distinct FEM solves of the plan."""
        return len({j.key for j in self.fem_jobs})

    def describe(self) -> str:
        """Human-readable plan (what ``femgran run --dry-run`` prints)."""
        s = self.scene
        lines = [f"scene {s.study.name} ({s.source}): {', '.join(self.items)}",
                 f"planes: {', '.join(self.planes)}; f range {s.study.f_range_Hz[0]:g}-{s.study.f_range_Hz[1]:g} Hz"]
        if self.fem_jobs:
            n_reuse = self.n_solves - len(self.to_compute)
            lines.append(f"finite elements: {self.n_solves} solves, {n_reuse} reused from the cache, "
                         f"{len(self.to_compute)} to compute (modes up to {self.f_cutoff_Hz / 1e3:.1f} kHz)")
            lines += ["  " + j.describe() for j in self.fem_jobs]
        else:
            lines.append("finite elements: none (rigid substrate: gmsh and scikit-fem are not imported)")
        lines.append("then:")
        lines += [f"  {st}" for st in self.lattice_steps]
        return "\n".join(lines)

    def as_dict(self) -> dict:
        """JSON-ready plan."""
        return {"scene": self.scene.study.name, "items": list(self.items), "planes": list(self.planes),
                "f_cutoff_Hz": self.f_cutoff_Hz,
                "fem_jobs": [{"role": j.role, "label": j.label, "D_mm": j.spec.diameter * 1e3,
                              "H_mm": j.spec.height * 1e3, "mesh_size_mm": j.spec.cylinder().mesh_size * 1e3,
                              "f_cutoff_Hz": j.f_cutoff_Hz, "cached": j.cached, "key": j.key}
                             for j in self.fem_jobs],
                "lattice_steps": list(self.lattice_steps)}


def setup_for(scene: Scene, magnet_material=None) -> ChainSetup:
    """The rigid-substrate chain of a scene (contact shear model of ``[contacts]``)."""
    from .materials import NDFEB

    c = scene.contacts
    return paper_setup(F0=c.F0_N, F=c.F_N, bead_diameter=scene.beads.diameter_mm * 1e-3,
                       bead=scene.beads.material, magnet=magnet_material or NDFEB, p=scene.beads.p,
                       shear_model="hertz" if c.shear_model == "value" else c.shear_model,
                       elastic_length=c.lambda_um * 1e-6,
                       Kt_S=c.Kt_S_N_per_m if c.shear_model == "value" else None)


def _items(scene: Scene) -> tuple:
    items = set(scene.study.compute)
    if "hypothesis" in items:  # DESIGN §6: the hypothesis study shows all of these
        items |= {"magnet-modes", "compliance", "dispersion", "coupled-dispersion", "chain-spectrum"}
    if items & {"chain-spectrum", "complex-bands"}:  # their figures shade the predicted gaps
        items.add("dispersion")
    from .scene import COMPUTE_ITEMS

    return tuple(i for i in COMPUTE_ITEMS if i in items)


def _magnet_spec(scene: Scene, m, **changes):
    from .fem.magnet import MagnetSpec

    fields = dict(diameter=m.diameter_mm * 1e-3, height=m.height_mm * 1e-3, material=m.material,
                  support=m.support, glue_thickness=m.glue_thickness_um * 1e-6,
                  element_order=scene.mesh.order, resolution=scene.mesh.resolution)
    fields.update(changes)
    return MagnetSpec(**fields)


def _top_band_Hz(scene: Scene) -> float:
    """Highest rigid-substrate band frequency (over all planes) of the scene's chain."""
    from .coupled import coupled_cell
    from .lattice import solve_frequencies

    setup = setup_for(scene)
    k = np.linspace(0.0, math.pi / setup.lattice_constant, 65)
    freqs = solve_frequencies(coupled_cell(setup, None), k, planes=scene.study.planes)
    return max(float(f.max()) for f in freqs.values())


def plan_scene(scene: Scene, cache=None) -> Plan:
    """The minimal work for ``scene``; ``cache``: a :class:`~femgran._cache.ResultCache` (default: the user's)."""
    from ._cache import ResultCache, result_key

    cache = cache if cache is not None else ResultCache()
    items = _items(scene)
    planes = scene.study.planes
    f_hi = scene.study.f_range_Hz[1]
    f_need = f_hi
    if "coupled-dispersion" in items:
        f_need = max(f_need, _top_band_Hz(scene))
    cutoff = scene.mesh.cutoff_factor * f_need
    jobs = []

    def job(role, label, spec, f_cut, min_modes, reduce):
        from .fem.solution import magnet_inputs

        key = result_key("magnet-solution", magnet_inputs(spec, f_cut, min_modes, reduce))
        jobs.append(FemJob(role, label, spec, f_cut, min_modes, reduce, key, cache.has("magnet-solution", key)))

    uses_magnets = scene.uses_fem and scene.magnets
    if uses_magnets:
        from .fem.solution import coarse_spec

        for m in scene.magnets:
            spec = _magnet_spec(scene, m)
            job("magnet", m.name, spec, cutoff, 4, "coupled-dispersion" in items)
            if "magnet-modes" in items or "compliance" in items or "hypothesis" in items:
                job("error", m.name, coarse_spec(spec, scene.mesh.error_factor), 0.0, 4, False)
    if "hypothesis" in items:
        from .fem.geometry import default_mesh_size

        fac = scene.map.mesh_factor
        for D in scene.map.diameters_mm:
            for H in scene.map.heights_mm:
                h = fac * default_mesh_size(D * 1e-3, H * 1e-3, scene.mesh.resolution == "fine")
                job("map", f"D{D:g}-H{H:g}", _magnet_spec(scene, scene.magnets[0], diameter=D * 1e-3,
                                                          height=H * 1e-3, mesh_size=h), 0.0, 4, False)
        for m in scene.magnets:
            spec = _magnet_spec(scene, m)
            h = fac * default_mesh_size(spec.diameter, spec.height, scene.mesh.resolution == "fine")
            job("map-check", m.name, _magnet_spec(scene, m, mesh_size=h), 0.0, 4, False)
    if "substrate-table" in items and scene.table.diameters_mm is not None:
        from .scene import MagnetEntry

        base = scene.magnets[0] if scene.magnets else None
        for D in scene.table.diameters_mm:
            for H in scene.table.heights_mm:
                m = base or MagnetEntry(name="table", diameter_mm=D, height_mm=H)
                job("table", f"D{D:g}-H{H:g}", _magnet_spec(scene, m, diameter=D * 1e-3, height=H * 1e-3),
                    scene.mesh.cutoff_factor * f_hi, 4, False)
    # the heaviest solves first, so two workers finish together
    jobs.sort(key=lambda j: -_cost(j))

    steps = ["contact stiffnesses (Hertz-Mindlin)"]
    if "dispersion" in items:
        steps.append(f"rigid-substrate dispersion, {', '.join(planes)} ({scene.study.nk} k-points)")
    if "hypothesis" in items:
        steps.append(f"fit K̃_S to the measured {scene.study.measured_gap_edge_Hz:g} Hz; gap edges Hertz/rough on "
                     "rigid and FEM magnets; verdicts; (D, H) map")
    if "substrate-table" in items:
        t = scene.table
        steps.append(f"substrate table ({t.n_frequencies} frequencies x {len(t.shear_models)} shear models)")
    names = [m.name for m in scene.magnets] if uses_magnets else []
    if "coupled-dispersion" in items:
        steps += [f"coupled dispersion on magnet {n} ({', '.join(planes)})" for n in names]
    subs = ["rigid"] + names
    if "complex-bands" in items:
        steps.append(f"complex bands k(f), {', '.join(planes)}: {', '.join(subs)}")
    if "chain-spectrum" in items:
        steps.append(f"finite chains {list(scene.chain.beads)} beads, drive {scene.chain.drive}: {', '.join(subs)}")
    steps.append("report.md, figures, CSVs, provenance.json")
    return Plan(scene, items, tuple(jobs), tuple(steps), cutoff if uses_magnets else 0.0, planes)


def _cost(job: FemJob) -> float:
    s = job.spec
    h = s.cylinder().mesh_size
    return s.diameter**2 * s.height / h**3 * (3 if job.f_cutoff_Hz > 0 else 1)


# ----------------------------------------------------------------------------- running


def _solve_job(spec, f_cutoff_Hz, min_modes, reduce, backend):
    from .fem.solution import solve_magnet

    return solve_magnet(spec, f_cutoff_Hz, min_modes=min_modes, reduce=reduce, backend=backend)


def _run_fem_jobs(plan: Plan, cache, workers: int | None, progress: bool) -> tuple[dict, int]:
    """Solutions by job key (from the cache, or solved in parallel and stored as each finishes),
    and how many were solved (an unreadable cache entry is solved again)."""
    import os

    out = {}
    todo = []
    for j in plan.fem_jobs:
        if j.key in out or any(t.key == j.key for t in todo):  # the same solve under two roles
            continue
        sol = cache.load("magnet-solution", j.key) if j.cached else None
        if sol is None:
            todo.append(j)
        else:
            out[j.key] = sol
    if not todo:
        return out, 0
    if len(todo) > len(plan.to_compute):
        _progress(f"{len(todo) - len(plan.to_compute)} cache entries unreadable: solving them again", progress)
    from tqdm import tqdm

    backend = plan.scene.mesh.backend
    n = min(workers or os.cpu_count() or 1, len(todo))
    bar = tqdm(total=len(todo), desc="finite elements", disable=not progress, leave=False)
    try:
        if n == 1:
            for j in todo:
                bar.set_postfix_str(f"{j.role} {j.label}")
                out[j.key] = _solve_job(j.spec, j.f_cutoff_Hz, j.min_modes, j.reduce, backend)
                cache.store("magnet-solution", j.key, out[j.key])
                bar.update()
        else:
            from ._parallel import run_on_processes

            def done(i, sol):
                out[todo[i].key] = sol
                cache.store("magnet-solution", todo[i].key, sol)
                bar.update()

            run_on_processes(_solve_job, [(j.spec, j.f_cutoff_Hz, j.min_modes, j.reduce, backend) for j in todo],
                             n, done)
    finally:
        bar.close()
    return out, len(todo)


@dataclass(frozen=True, eq=False)
class MagnetResult:
    """Everything the study derives for one scene magnet."""

    name: str
    entry: object  # MagnetEntry
    solution: object  # MagnetSolution
    coarse: object  # MagnetSolution on the coarser mesh, or None
    error_factor: float
    setup: ChainSetup  # rigid chain with this magnet's contact (Hertz or the scene's model)

    @property
    def f_flex1_error_rel(self) -> float | None:
        """Two-level (Richardson, rate 2) estimate of the relative error of f_flex1."""
        from .fem.solution import two_level_error

        if self.coarse is None:
            return None
        return two_level_error(self.solution.f_flex1_Hz, self.coarse.f_flex1_Hz, self.error_factor)


@dataclass(frozen=True, eq=False)
class StudyResult:
    """The study's results (see :func:`run_study`); arrays in SI, frequencies in Hz.

    Attributes
    ----------
    plan : Plan
    setup : ChainSetup
        The rigid-substrate chain of ``[contacts]``.
    magnets : list of MagnetResult
    dispersion : femgran.lattice.Dispersion or None
    coupled : dict of str to (Dispersion, participation ndarray)
    complex_bands : dict of str to ComplexBands (``rigid`` and each magnet)
    spectra : dict of str to list of ChainSpectrum (one per bead count)
    table : (columns, rows) or None
    hypothesis : dict or None
        Per magnet and contact model: K̃_S, K̃_S,eff and gap edges; the map; verdicts.
    timings_s : dict
    reused : int
        FEM solves taken from the cache.
    """

    plan: Plan
    setup: ChainSetup
    magnets: list
    dispersion: object
    coupled: dict
    complex_bands: dict
    spectra: dict
    table: object
    hypothesis: dict | None
    timings_s: dict = field(default_factory=dict)
    reused: int = 0


def _progress(msg: str, enabled: bool) -> None:
    if enabled:
        import sys

        print(f"femgran: {msg}", file=sys.stderr, flush=True)


def run_study(plan: Plan, *, cache=None, workers: int | None = None, progress: bool = True) -> StudyResult:
    """Execute a plan; returns the :class:`StudyResult`.

    FEM jobs not in the cache run on ``workers`` local processes (default: the CPU
    count) and are stored in the cache as each finishes.
    """
    from ._cache import ResultCache
    from .lattice import analyse_dispersion, bead_chain_cell

    cache = cache if cache is not None else ResultCache()
    scene, items, planes = plan.scene, plan.items, list(plan.planes)
    timings = {}
    t0 = time.perf_counter()
    n_todo = len(plan.to_compute)
    if plan.fem_jobs:
        _progress(f"finite elements: {n_todo} of {plan.n_solves} solves to compute", progress)
    sols, n_todo = _run_fem_jobs(plan, cache, workers, progress)
    timings["fem"] = time.perf_counter() - t0
    by_role = {}
    for j in plan.fem_jobs:
        by_role.setdefault(j.role, {})[j.label] = sols[j.key]

    setup = setup_for(scene)
    magnets = []
    for m in scene.magnets if "magnet" in by_role else ():
        s_m = setup_for(scene, m.material)
        magnets.append(MagnetResult(m.name, m, by_role["magnet"][m.name], by_role.get("error", {}).get(m.name),
                                    scene.mesh.error_factor, s_m))

    t = time.perf_counter()
    dispersion = None
    if "dispersion" in items:
        _progress("rigid-substrate dispersion", progress)
        dispersion = analyse_dispersion(bead_chain_cell(setup), nk=scene.study.nk, planes=planes)
    timings["dispersion"] = time.perf_counter() - t

    t = time.perf_counter()
    hyp = _hypothesis(scene, magnets, by_role) if "hypothesis" in items else None
    timings["hypothesis"] = time.perf_counter() - t

    t = time.perf_counter()
    coupled = {}
    if "coupled-dispersion" in items:
        from .coupled import coupled_cell, magnet_participation

        for mr in magnets:
            _progress(f"coupled dispersion on magnet {mr.name}", progress)
            d = analyse_dispersion(coupled_cell(mr.setup, mr.solution.reduced), nk=scene.study.nk, planes=planes)
            coupled[mr.name] = (d, magnet_participation(d.bands))
        if hyp is not None:
            for mr in magnets:
                d, _ = coupled[mr.name]
                b = d.bands.in_plane("sagittal") if "sagittal" in planes else None
                hyp["magnets"][mr.name]["gap_edge_coupled_Hz"] = None if b is None else float(b.frequencies[:, 0].min())
    timings["coupled"] = time.perf_counter() - t

    t = time.perf_counter()
    lo, hi = scene.study.f_range_Hz
    f_complex = np.linspace(lo, hi, 150)
    f_chain = np.linspace(lo, hi, scene.study.n_frequencies)
    subs = {"rigid": None}
    if "complex-bands" in items or "chain-spectrum" in items:  # C(f) only where it is used
        for mr in magnets:
            subs[mr.name] = _dynamic_substrate(mr, (f_complex, f_chain))
    cbands = {}
    if "complex-bands" in items:
        from .lattice import complex_bands

        _progress("complex bands", progress)
        for name, sub in subs.items():
            cbands[name] = complex_bands(setup if name == "rigid" else _mr(magnets, name).setup, f_complex,
                                         substrate=sub, planes=planes)
    timings["complex_bands"] = time.perf_counter() - t

    t = time.perf_counter()
    spectra = {}
    if "chain-spectrum" in items:
        from .chain import finite_chain_spectrum

        _progress("finite-chain spectra", progress)
        ch = scene.chain
        # the drive excites only its own plane (the planes decouple): solve that one alone
        drive_plane = "horizontal" if ch.drive == "z" else "sagittal"
        for name, sub in subs.items():
            s = setup if name == "rigid" else _mr(magnets, name).setup
            spectra[name] = [finite_chain_spectrum(s, n, f_chain, drive=ch.drive, loss_factor=ch.loss_factor,
                                                   substrate=sub, planes=[drive_plane], drive_kind=ch.drive_kind)
                             for n in ch.beads]
    timings["chain"] = time.perf_counter() - t

    t = time.perf_counter()
    table = _table(scene, magnets, by_role.get("table", {})) if "substrate-table" in items else None
    timings["table"] = time.perf_counter() - t
    return StudyResult(plan, setup, magnets, dispersion, coupled, cbands, spectra, table, hyp, timings,
                       reused=plan.n_solves - n_todo)


def _mr(magnets, name):
    return next(m for m in magnets if m.name == name)


def _dynamic_substrate(mr: MagnetResult, f_grids):
    """f -> (Kt_Sx, Kt_N, Kt_Sz, Kt_T) of the contact in series with the magnet's C(f), tabulated.

    C(f) is evaluated once, vectorised, on the union of the frequency grids the study
    uses; the returned function looks frequencies up (exact floats of those grids).
    """
    from .substrate import series_stiffness

    f = np.unique(np.concatenate([np.asarray(g, dtype=float) for g in f_grids]))
    ic = mr.solution.compliance
    C = ic.dynamic(f)
    lat = 0.5 * (C[:, 0, 0] + C[:, 2, 2])  # axisymmetric: one lateral value for x and z
    s = mr.setup
    ks, kn, kt = (series_stiffness(s.Kt_S, lat), series_stiffness(s.Kt_N, C[:, 1, 1]),
                  series_stiffness(s.Kt_T, C[:, 3, 3]))
    table = {float(fi): (ks[i], kn[i], ks[i], kt[i]) for i, fi in enumerate(f)}

    def stiffness(fi):
        try:
            return table[float(fi)]
        except KeyError:
            raise ValueError(f"frequency {fi} Hz is not on the study's grid") from None

    return stiffness


def _contact(scene: Scene, material):
    """Hertz–Mindlin stiffnesses of the scene's bead on a flat of ``material`` at F."""
    return hertz_sphere_on_flat(scene.contacts.F_N, 0.5e-3 * scene.beads.diameter_mm, scene.beads.material, material)


def _edge_on(setup: ChainSetup, kts: float, ktn: float, ktt: float, compliance=None) -> tuple[float, float]:
    """(K̃_S,eff, lower gap edge) of a contact (kts, ktn, ktt) on a rigid magnet or in series with ``compliance``."""
    from .lattice import lower_gap_edge_Hz
    from .substrate import chain_on_magnet

    if compliance is None:
        return kts, lower_gap_edge_Hz(setup.with_substrate(Kt_S=kts, Kt_N=ktn, Kt_T=ktt))
    eff, chain = chain_on_magnet(setup, kts, ktn, ktt, compliance.diagonal(compliance.matrix))
    return eff.Kt_S_eff, lower_gap_edge_Hz(chain)


def _hypothesis(scene: Scene, magnets: list, by_role: dict) -> dict:
    """DESIGN §6: per magnet, K̃_S (Hertz, rough, fitted), K̃_S,eff, gap edges, verdict; the map."""
    from .fem.solution import two_level_error
    from .lattice import fit_substrate_shear

    measured = scene.study.measured_gap_edge_Hz
    tol = scene.study.verdict_tolerance
    lam = scene.contacts.lambda_um * 1e-6
    out = {"measured_gap_edge_Hz": measured, "magnets": {}}
    for mr in magnets:
        c = _contact(scene, mr.entry.material)
        s = mr.setup
        kts = {"hertz": c.shear, "rough": rough_shear_stiffness(scene.contacts.F_N, lam)}
        fitted = fit_substrate_shear(measured, s.with_substrate(Kt_N=c.normal, Kt_T=c.torsion))
        kts["fitted"] = fitted
        out.setdefault("fitted_Kt_S", fitted)
        rec = {"Kt_S_contact": {}, "Kt_S_eff": {}, "gap_edge_Hz": {}, "gap_edge_error_rel": {}}
        for model, k in kts.items():
            _, rigid = _edge_on(s, k, c.normal, c.torsion)
            keff, fem = _edge_on(s, k, c.normal, c.torsion, mr.solution.compliance)
            rec["Kt_S_contact"][model] = k
            rec["Kt_S_eff"][model] = keff
            rec["gap_edge_Hz"][f"{model}_rigid"] = rigid
            rec["gap_edge_Hz"][f"{model}_fem"] = fem
            if mr.coarse is not None:
                _, fem_c = _edge_on(s, k, c.normal, c.torsion, mr.coarse.compliance)
                rec["gap_edge_error_rel"][f"{model}_fem"] = two_level_error(fem, fem_c, mr.error_factor)
        if mr.coarse is not None:
            rec["C_lat_error_rel"] = two_level_error(mr.solution.lateral_compliance, mr.coarse.lateral_compliance,
                                                     mr.error_factor)
        rec["f_flex1_Hz"] = mr.solution.f_flex1_Hz
        rec["f_flex1_error_rel"] = mr.f_flex1_error_rel
        rec["paper_f_flex1_Hz"] = mr.entry.paper_f_flex1_Hz
        rec["C_lat_m_per_N"] = mr.solution.lateral_compliance
        rec["verdict"], rec["explains"] = _verdict(mr, rec, measured, tol)
        out["magnets"][mr.name] = rec
    out["map"] = _map(scene, by_role, magnets)
    return out


def _verdict(mr: MagnetResult, rec: dict, measured: float, tol: float) -> tuple[str, bool]:
    g = rec["gap_edge_Hz"]
    e_fem, e_rigid = g["hertz_fem"], g["hertz_rigid"]
    drop = 1 - rec["Kt_S_eff"]["hertz"] / rec["Kt_S_contact"]["hertz"]
    dev = e_fem / measured - 1
    explains = abs(dev) <= tol
    head = (f"Magnet {mr.name} (D = {mr.entry.diameter_mm:g} mm, H = {mr.entry.height_mm:g} mm, "
            f"f_flex1 = {rec['f_flex1_Hz']:.0f} Hz): its compliance lowers the Hertz K̃_S by {100 * drop:.1f} % "
            f"and moves the predicted gap edge from {e_rigid:.0f} Hz (rigid magnet) to {e_fem:.0f} Hz, ")
    if explains:
        tail = (f"{100 * abs(dev):.1f} % from the measured {measured:.0f} Hz: within {100 * tol:g} %, "
                "magnet compliance explains the measured gap.")
    else:
        tail = (f"{100 * dev:+.1f} % from the measured {measured:.0f} Hz: outside {100 * tol:g} %, "
                "magnet compliance does not explain the measured gap.")
    return head + tail, explains


def _map(scene: Scene, by_role: dict, magnets: list) -> dict:
    """Gap edge (Hertz contact on the FEM magnet, static) and f_flex1 over the (D, H) grid."""
    from .fem.solution import two_level_error

    D = np.array(scene.map.diameters_mm)
    H = np.array(scene.map.heights_mm)
    f1 = np.empty((D.size, H.size))
    edge = np.empty_like(f1)
    mat = scene.magnets[0].material
    c = _contact(scene, mat)
    s = setup_for(scene, mat)
    for i, d in enumerate(D):
        for j, h in enumerate(H):
            sol = by_role["map"][f"D{d:g}-H{h:g}"]
            f1[i, j] = sol.f_flex1_Hz
            edge[i, j] = _edge_on(s, c.shear, c.normal, c.torsion, sol.compliance)[1]
    checks = {}
    for mr in magnets:
        chk = by_role.get("map-check", {}).get(mr.name)
        if chk is None:
            continue
        cc = _contact(scene, mr.entry.material)
        e_map = _edge_on(mr.setup, cc.shear, cc.normal, cc.torsion, chk.compliance)[1]
        e_def = _edge_on(mr.setup, cc.shear, cc.normal, cc.torsion, mr.solution.compliance)[1]
        # the map level against the default one; its error is that plus the default's own
        diff = abs(chk.f_flex1_Hz / mr.solution.f_flex1_Hz - 1)
        checks[mr.name] = {"f_flex1_diff_rel": diff, "gap_edge_diff_rel": abs(e_map / e_def - 1),
                           "f_flex1_error_rel": diff + (mr.f_flex1_error_rel or 0.0),
                           "mesh_factor": scene.map.mesh_factor}
    return {"D_mm": D, "H_mm": H, "f_flex1_Hz": f1, "gap_edge_Hz": edge, "checks": checks,
            "contour_f_flex1_Hz": magnets[0].entry.paper_f_flex1_Hz if magnets and magnets[0].entry.paper_f_flex1_Hz
            else 3400.0}


def _table(scene: Scene, magnets: list, extra: dict):
    """Substrate-stiffness table rows (``femgran table`` columns) from the solved magnets."""
    from .fem.sweep import TABLE_COLUMNS, GeometryResult, SweepSpec, _rows_for

    t = scene.table
    f = tuple(np.linspace(0.0, scene.study.f_range_Hz[1], t.n_frequencies).tolist()) if t.n_frequencies > 1 else (0.0,)
    sols = list(extra.values()) if extra else [mr.solution for mr in magnets]
    from .materials import NDFEB

    mat = scene.magnets[0].material if scene.magnets else NDFEB
    setup = setup_for(scene, mat)
    forces = t.forces_N or (scene.contacts.F_N,)
    rows = []
    for sol in sols:
        ic = sol.compliance
        g = GeometryResult(sol.spec.diameter, sol.spec.height, ic.static, ic.static2, ic.omega, ic.gains,
                           sol.f_flex1_Hz, sol.ndof, int(ic.omega.size), sol.wall_s)
        sweep = SweepSpec(diameters=(g.diameter,), heights=(g.height,), forces=tuple(forces),
                          shear_models=t.shear_models, frequencies=f, setup=setup, magnet=mat,
                          elastic_length=scene.contacts.lambda_um * 1e-6, Kt_S_value=scene.contacts.Kt_S_N_per_m)
        rows += _rows_for(g, sweep)
    return TABLE_COLUMNS, rows


def hypothesis_json(result: StudyResult) -> dict:
    """The ``femgran run --json`` object (keys fixed by issue 6; extra keys are additions)."""
    hyp = result.hypothesis
    if hyp is None:
        return {"scene": result.plan.scene.study.name, "items": list(result.plan.items), "magnets": [],
                "measured_gap_edge_Hz": result.plan.scene.study.measured_gap_edge_Hz, "fitted_Kt_S": None}
    mags = []
    for mr in result.magnets:
        r = hyp["magnets"][mr.name]
        g = r["gap_edge_Hz"]
        mags.append({
            "name": mr.name, "D_mm": mr.entry.diameter_mm, "H_mm": mr.entry.height_mm,
            "f_flex1_Hz": r["f_flex1_Hz"], "f_flex1_error_rel": r["f_flex1_error_rel"],
            "Kt_S_eff": r["Kt_S_eff"]["hertz"],
            "gap_edge_Hz": {k: g[k] for k in ("hertz_rigid", "hertz_fem", "rough_rigid", "rough_fem")},
            "verdict": r["verdict"],
            # additions
            "paper_f_flex1_Hz": r["paper_f_flex1_Hz"], "explains": r["explains"],
            "Kt_S_contact": r["Kt_S_contact"], "Kt_S_eff_by_model": r["Kt_S_eff"],
            "gap_edge_fitted_fem_Hz": g["fitted_fem"], "gap_edge_coupled_Hz": r.get("gap_edge_coupled_Hz"),
            "gap_edge_error_rel": r["gap_edge_error_rel"],
        })
    return {"magnets": mags, "measured_gap_edge_Hz": hyp["measured_gap_edge_Hz"], "fitted_Kt_S": hyp["fitted_Kt_S"],
            "scene": result.plan.scene.study.name}
