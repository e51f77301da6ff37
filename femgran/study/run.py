"""Running a plan: the FEM jobs (cached as they finish, so an interrupted run resumes), then the lattice side.

:func:`run_study` returns a :class:`StudyResult` of typed parts: the solved
magnets, the rigid and coupled dispersions, complex bands, finite-chain spectra,
the substrate table and the :class:`~femgran.study.hypothesis.Hypothesis`.
"""

from __future__ import annotations

import os
import sys
import time
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field

import numpy as np

from .._cache import ResultCache
from .._codec import memo_key, memoized, recall, remember
from .._parallel import (one_blas_thread, refuse_in_a_bootstrapping_worker, run_on_dask, run_on_processes,
                         start_forked)
from ..coupling import coupled_cell, dynamic_substrate, magnet_participation
from ..coupling.tables import TABLE_COLUMNS, SweepSpec, table_rows
from ..fem.solution import MagnetSolution, solve_calibrated, solve_magnet, two_level_error
from ..lattice import (
    ChainSetup,
    ComplexBands,
    Dispersion,
    analyse_dispersion,
    bead_chain_cell,
    complex_bands,
    finite_chain_spectrum,
)
from ..materials import NDFEB
from .forces import ArrayForces, MagnetForce, array_forces, bead_bead_force_of, force_of, magnet_force
from .competing import CompetingExplanations, competing_explanations, explanation_result_types
from .hypothesis import Hypothesis, hypothesis
from .joint import JOINT_RESULT_TYPES, ForceGrid, JointMagnets, JointResult, joint_test
from .plan import CALIBRATION_RTOL, Plan, Solutions, convention_fields, joint_force_heights, setup_for
from .scene import MagnetEntry, Scene

__all__ = ["MagnetResult", "CoupledDispersion", "SubstrateTable", "StudyResult", "run_study"]


@dataclass(frozen=True, eq=False)
class MagnetResult:
    """Everything the study derives for one scene magnet."""

    name: str
    entry: MagnetEntry
    solution: MagnetSolution
    coarse: MagnetSolution | None  # the same magnet on a coarser mesh (error estimates)
    error_factor: float
    setup: ChainSetup  # rigid chain with this magnet's contact (Hertz or the scene's model) at F_N
    F_N: float = 0.0  # the bead-magnet force used [N]
    force: MagnetForce | None = None  # the magnet's computed pull on the bead (None if not asked)
    array: ArrayForces | None = None  # F and F0 of the chain on an array of these magnets (F_N = "magnetic-array")
    F0_N: float | None = None  # the bead-bead force of this magnet's chain [N] (None: [contacts] F0_N)

    @property
    def f_flex1_error_rel(self) -> float | None:
        """Two-level (Richardson, rate 2) estimate of the relative error of f_flex1."""
        if self.coarse is None:
            return None
        return two_level_error(self.solution.f_flex1_Hz, self.coarse.f_flex1_Hz, self.error_factor)


@dataclass(frozen=True, eq=False)
class CoupledDispersion:
    """The dispersion of the chain on one FEM magnet and the magnet's share of each band's energy."""

    dispersion: Dispersion
    participation: np.ndarray  # (nk, nb)

    @property
    def lower_edge_Hz(self) -> float | None:
        """Bottom of the lowest sagittal band (None if the sagittal plane was not solved)."""
        b = self.dispersion.bands
        return float(b.in_plane("sagittal").frequencies[:, 0].min()) if "sagittal" in b.plane_names else None


@dataclass(frozen=True)
class SubstrateTable:
    """Rows of the substrate-stiffness table (``columns`` order)."""

    columns: tuple
    rows: list


@dataclass(frozen=True, eq=False)
class StudyResult:
    """The study's results (see :func:`run_study`); arrays in SI, frequencies in Hz.

    Attributes
    ----------
    plan : Plan
    setup : ChainSetup
        The rigid-substrate chain of ``[contacts]``.
    magnets : list of MagnetResult
    dispersion : Dispersion or None
    coupled : dict of str to CoupledDispersion
    complex_bands : dict of str to ComplexBands
        Per substrate (``rigid`` and each magnet), every plane solved.
    complex_bands_by_plane : dict of str to dict of str to ComplexBands
        The same, per plane.
    spectra : dict of str to list of ChainSpectrum (one per bead count)
    table : SubstrateTable or None
    hypothesis : Hypothesis or None
        Per-magnet numbers (static diagnostic, dynamic edge, forces) and the (D, H) map.
    explanations : CompetingExplanations or None
        The hypothesis test: H0-H3 fitted and judged on every observable, over the unknowns.
    timings_s : dict
    reused : int
        FEM solves taken from the cache.
    """

    plan: Plan
    setup: ChainSetup
    magnets: list
    dispersion: Dispersion | None
    coupled: dict
    complex_bands: dict
    spectra: dict
    table: SubstrateTable | None
    hypothesis: Hypothesis | None
    timings_s: dict = field(default_factory=dict)
    reused: int = 0
    explanations: CompetingExplanations | None = None
    complex_bands_by_plane: dict = field(default_factory=dict)
    #: the joint test (scenes with a [joint] table): every hypothesis on every measurement, unknowns jointly
    joint: JointResult | None = None
    def magnet(self, name: str) -> MagnetResult:
        """The scene magnet called ``name``."""
        return next(m for m in self.magnets if m.name == name)


def _progress(msg: str, enabled: bool) -> None:
    if enabled:
        print(f"femgran: {msg}", file=sys.stderr, flush=True)


def _solve_job(spec, f_cutoff_Hz, min_modes, reduce, backend, calibrate_Hz=0.0, convention="",
               convention_args=None, method="3d"):
    if convention:
        from .conventions import solve_convention

        folder, short_mesh_factor, fields = convention_args
        return solve_convention(convention, f_cutoff_Hz, short_mesh_factor=short_mesh_factor, min_modes=min_modes,
                                backend=backend, cache=ResultCache(folder), method=method, **fields)
    if calibrate_Hz > 0:
        return solve_calibrated(spec, calibrate_Hz, f_cutoff_Hz, rtol=CALIBRATION_RTOL, min_modes=min_modes,
                                reduce=reduce, backend=backend, method=method)
    return solve_magnet(spec, f_cutoff_Hz, min_modes=min_modes, reduce=reduce, backend=backend, method=method)


def _load_solution(cache, key: str, kind: str = "magnet-solution"):
    """A cached solution (a MagnetSolution, or a ConventionSolution for that kind), or None if absent, not a
    readable record, or outside its shapes and physical ranges (:meth:`MagnetSolution.check`)."""
    from .conventions import ConventionSolution

    def build(arrays, meta):
        if kind == "convention-solution":
            sol = ConventionSolution.from_record(arrays, meta)
            for part in (sol.tall, sol.short):
                if part is not None:
                    part.check()
            return sol
        return MagnetSolution.from_record(arrays, meta).check()

    return cache.read(kind, key, build)


def _pending(plan: Plan, cache) -> tuple[dict, list]:
    """Solutions the cache holds, and the distinct jobs still to solve (a solve serving two roles once)."""
    out, todo = {}, []
    for j in plan.fem_jobs:
        if j.key in out or any(t.key == j.key for t in todo):
            continue
        sol = _load_solution(cache, j.key, j.kind) if j.cached else None
        if sol is None:
            todo.append(j)
        else:
            out[j.key] = sol
    return out, todo


def _claim(todo: list, out: dict, cache) -> tuple[list, list, dict]:
    """Split ``todo`` into the jobs this run computes (claimed) and those another run is computing."""
    mine, theirs, claims = [], [], {}
    for j in todo:
        c = cache.claim(j.kind, j.key)
        if c is None:
            theirs.append(j)
            continue
        sol = _load_solution(cache, j.key, j.kind)  # finished by another run since the plan was made
        if sol is not None:
            out[j.key] = sol
            c.release()
        else:
            mine.append(j)
            claims[j.key] = c
    return mine, theirs, claims


def _solve_all(jobs: list, plan: Plan, cache, claims: dict, out: dict, workers: int | None, progress: bool,
               scheduler: str | None = None, scheduler_timeout_s: float = 10.0) -> None:
    """Solve ``jobs`` on local processes, or on the Dask cluster at ``scheduler``; each is stored (and its
    claim released) here as it finishes."""
    from tqdm import tqdm

    if not jobs:
        return
    backend = plan.scene.mesh.backend
    n = min(workers or os.cpu_count() or 1, len(jobs))
    bar = tqdm(total=len(jobs), desc="finite elements", disable=not progress, leave=False)

    def done(i, sol):
        out[jobs[i].key] = sol
        cache.store(jobs[i].kind, jobs[i].key, *sol.to_record())
        claims.pop(jobs[i].key).release()
        bar.update()

    try:
        conv = ((str(cache.folder.parent), plan.scene.hypotheses.short_mesh_factor, convention_fields(plan.scene))
                if any(j.convention for j in jobs) else None)
        calls = [(j.spec, j.f_cutoff_Hz, j.min_modes, j.reduce, backend, j.calibrate_Hz, j.convention,
                  conv if j.convention else None, j.method) for j in jobs]
        if scheduler:
            run_on_dask(_solve_job, calls, scheduler, done, scheduler_timeout_s)
        else:
            run_on_processes(_solve_job, calls, n, done, names=[f"the {j.role} magnet {j.label}" for j in jobs])
    finally:
        bar.close()


def _run_fem_jobs(plan: Plan, cache, workers: int | None, progress: bool, scheduler: str | None = None,
                  scheduler_timeout_s: float = 10.0) -> tuple[dict, int]:
    """Solutions by job key (from the cache, or solved in parallel and stored as each finishes),
    and how many this run solved.

    Concurrent runs on one cache share work: a job another run is solving (it holds
    the entry's claim) is waited for and read back, not solved twice. An unreadable
    entry is solved again.
    """
    out, todo = _pending(plan, cache)
    if not todo:
        return out, 0
    if len(todo) > len(plan.to_compute):
        _progress(f"{len(todo) - len(plan.to_compute)} cache entries unreadable: solving them again", progress)
    mine, theirs, claims = _claim(todo, out, cache)
    try:
        if theirs:
            _progress(f"{len(theirs)} solves are being computed by another run: this one waits for them", progress)
        _solve_all(mine, plan, cache, claims, out, workers, progress, scheduler, scheduler_timeout_s)
        late = []
        for j in theirs:  # the other run's: wait for its claim, then read its result
            c = cache.claim(j.kind, j.key, wait=True)
            sol = _load_solution(cache, j.key, j.kind)
            if sol is None:  # that run died before storing it
                late.append(j)
                claims[j.key] = c
            else:
                out[j.key] = sol
                c.release()
        _solve_all(late, plan, cache, claims, out, workers, progress, scheduler, scheduler_timeout_s)
    finally:
        for c in claims.values():
            c.release()
    solved = len(mine) + len(late)
    _progress(f"finite elements: {solved} solved by this run, {len(todo) - solved} by another", progress)
    return out, solved


@contextmanager
def _timed(timings: dict, name: str, lattice: bool = False):
    """Record the wall time of a block as ``timings[name]``; ``lattice``: on one BLAS thread (the lattice's
    matrices are tens of unknowns: threads only contend, and on a loaded machine they tripled the time)."""
    t = time.perf_counter()
    try:
        if lattice:
            with one_blas_thread():
                yield
        else:
            yield
    finally:
        timings[name] = time.perf_counter() - t


def run_study(plan: Plan, *, cache=None, workers: int | None = None, progress: bool = True,
              scheduler: str | None = None, scheduler_timeout_s: float = 10.0) -> StudyResult:
    """Execute a plan; returns the :class:`StudyResult`.

    FEM jobs not in the cache run on ``workers`` local processes (default: the CPU
    count), or on the Dask distributed cluster at ``scheduler`` (``tcp://host:8786``; the FEM solves and
    the joint test's array forces; its workers must see this machine's cache folder, as a local
    cluster's do), and are stored in the cache as each finishes. Everything the report shows is
    computed here: the report only renders it.
    """
    refuse_in_a_bootstrapping_worker("run_study")
    cache = cache if cache is not None else ResultCache()
    if cache.problem and plan.fem_jobs:
        _progress(cache.problem, progress)
    scene, items, planes = plan.scene, plan.items, list(plan.planes)
    timings = {}
    if plan.fem_jobs:
        _progress(f"finite elements: {len(plan.to_compute)} of {plan.n_solves} solves to compute", progress)
    with _timed(timings, "fem"):
        sols, n_solved = _run_fem_jobs(plan, cache, workers, progress, scheduler, scheduler_timeout_s)
    solved = Solutions.from_plan(plan, sols)
    setup = setup_for(scene)
    with _timed(timings, "forces"):
        magnets = _magnet_results(scene, items, solved, cache, progress)

    with _timed(timings, "dispersion", lattice=True):
        dispersion = None
        if "dispersion" in items:
            _progress("rigid-substrate dispersion", progress)
            dispersion = analyse_dispersion(bead_chain_cell(setup), nk=scene.study.nk, planes=planes)
    with _timed(timings, "coupled", lattice=True):
        coupled = {}
        for mr in magnets if "coupled-dispersion" in items else ():
            _progress(f"coupled dispersion on magnet {mr.name}", progress)
            d = analyse_dispersion(coupled_cell(mr.setup, mr.solution.reduced), nk=scene.study.nk, planes=planes)
            coupled[mr.name] = CoupledDispersion(d, magnet_participation(d.bands))
    with _timed(timings, "hypothesis", lattice=True):
        hyp = None
        if "hypothesis" in items:
            hyp = hypothesis(scene, magnets, solved, {n: c.lower_edge_Hz for n, c in coupled.items()}, cache)
    expl = joint = expl_key = None
    if "hypothesis" in items:  # the sweep of an earlier run with the same inputs and source: read, not computed
        with _timed(timings, "explanations"):
            expl_key = memo_key(cache, "explanations", (scene, magnets, solved.content()))
            expl = recall(cache, "explanations", expl_key, explanation_result_types(), CompetingExplanations)
        if expl is not None:
            _progress("hypotheses: the single-unknown sweep read from the cache", progress)
    if "hypothesis" in items and scene.joint.enabled and scene.magnets:
        with ExitStack() as stack:
            sweep = None
            if expl is None:
                # the single-unknown sweep is independent of the joint test: a forked child computes it beside the
                # joint stages (its "explanations" timing is the child's own time)
                _import_feature_extractor()
                sweep = stack.enter_context(start_forked(
                    lambda: _explanations(scene, magnets, solved, cache, progress, expl_key)))
            with _timed(timings, "joint-forces"):
                forces = joint_forces(scene, cache, workers, progress, scheduler, scheduler_timeout_s)
            if sweep is not None:
                sweep.check()  # a failed sweep stops the run here, not after the joint test
            with _timed(timings, "joint", lattice=True):
                joint = _joint(scene, forces, solved, cache, progress)
            if sweep is not None:
                expl, timings["explanations"] = sweep.result()
    elif "hypothesis" in items and expl is None:
        _import_feature_extractor()
        with _timed(timings, "explanations"):
            expl = _explanations(scene, magnets, solved, cache, progress, expl_key)
    cbands, cbands_by_plane, spectra = _waves(scene, items, planes, setup, magnets, timings, progress)
    with _timed(timings, "table", lattice=True):
        table = _table(scene, magnets, solved.table()) if "substrate-table" in items else None
    return StudyResult(plan, setup, magnets, dispersion, coupled, cbands, spectra, table, hyp, timings,
                       reused=plan.n_solves - n_solved, explanations=expl, complex_bands_by_plane=cbands_by_plane,
                       joint=joint)


def _import_feature_extractor() -> None:
    """The feature extractor's find_peaks, imported before the sweep and the joint test fork their workers, so
    they inherit it (each imported scipy.signal anew, most of it scipy.stats: about 1 s of a warm run on 2
    cores); not imported at all when both answers are read from the cache (0.8 s of a warm run)."""
    import scipy.signal  # noqa: F401


def _explanations(scene: Scene, magnets: list, solved: Solutions, cache, progress: bool,
                  key: str | None = None) -> CompetingExplanations:
    """The single-unknown sweep (:func:`competing_explanations`), on one BLAS thread; stored in the cache under
    ``key`` (:func:`femgran._codec.memo_key` of the scene, the magnets' results and every solution)."""
    with one_blas_thread():
        expl = competing_explanations(scene, magnets, solved, cache, lambda m: _progress(m, progress))
    remember(cache, "explanations", key, explanation_result_types(), expl)
    return expl


def _joint(scene: Scene, forces: ForceGrid, solved: Solutions, cache, progress: bool) -> JointResult:
    """The joint test (:func:`joint_test`), or its earlier result from the cache (same scene, forces, magnets and
    femgran source: :func:`femgran._codec.memo_key`)."""
    grid = solved.joint()
    magnets = JointMagnets(grid) if grid else None

    def compute() -> JointResult:
        _import_feature_extractor()
        return joint_test(scene, forces, magnets, lambda m: _progress(m, progress))

    joint, cached = memoized(cache, "joint-test", (scene, forces, magnets), JOINT_RESULT_TYPES, compute, JointResult)
    if cached:
        _progress("joint test: read from the cache", progress)
    return joint


def joint_forces(scene: Scene, cache=None, workers: int | None = None, progress: bool = True,
                 scheduler: str | None = None, scheduler_timeout_s: float = 10.0) -> ForceGrid:
    """The joint test's array forces: F and F0 over its diameters x force heights x polarities (cached entries)."""
    from ..fem.magnetostatics.array_table import array_force_table

    js = scene.joint
    H = joint_force_heights(scene)
    _progress(f"array forces: {len(js.diameters_mm)} x {len(H)} magnets x {len(js.polarities)} polarities "
              f"({js.array_beads} beads, level {js.force_level:g})", progress)
    table = array_force_table([d * 1e-3 for d in js.diameters_mm], [h * 1e-3 for h in H], polarities=js.polarities,
                              beads=js.array_beads, Br_T=scene.magnets[0].Br_T,
                              bead_diameter=scene.beads.diameter_mm * 1e-3, level=js.force_level, workers=workers,
                              cache=cache, progress=progress, scheduler=scheduler,
                              scheduler_timeout_s=scheduler_timeout_s)
    return ForceGrid.from_table(table)



def _magnet_results(scene: Scene, items, solved: Solutions, cache, progress: bool) -> list:
    """The scene magnets with their solutions and forces (computed when used, or for the hypothesis)."""
    out = []
    for m in scene.magnets if solved.has("magnet") else ():
        force = array = None
        if m.F_N == "magnetic" or "hypothesis" in items:
            _progress(f"bead-magnet pull of magnet {m.name} (magnetostatics)", progress)
            force = magnet_force(m.diameter_mm, m.height_mm, m.Br_T, scene.beads.diameter_mm, cache=cache)
        if m.F_N == "magnetic-array":
            _progress(f"F and F0 of {m.array_beads} beads on {m.polarity} {m.name} magnets (array magnetostatics)",
                      progress)
            array = array_forces(m.diameter_mm, m.height_mm, m.Br_T, scene.beads.diameter_mm, m.polarity,
                                 m.array_beads, cache=cache)
        F = force_of(scene, m, array if array is not None else force)
        F0 = bead_bead_force_of(scene, m, array)
        out.append(MagnetResult(m.name, m, solved.magnet(m.name), solved.error(m.name),
                                scene.mesh.error_factor, setup_for(scene, m.material, F, F0_N=F0), F, force, array,
                                F0))
    return out


def _waves(scene: Scene, items, planes, setup: ChainSetup, magnets: list, timings: dict,
           progress: bool) -> tuple[dict, dict, dict]:
    """Complex bands (all planes, and per plane) and finite-chain spectra on the rigid substrate and on each
    FEM magnet's C(f)."""
    lo, hi = scene.study.f_range_Hz
    f_complex = np.linspace(lo, hi, 150)
    f_chain = np.linspace(lo, hi, scene.study.n_frequencies)
    chains = {"rigid": (setup, None)}
    damped = {"rigid": None}  # the chain spectra see the magnets' modal loss; the complex bands are lossless
    if "complex-bands" in items or "chain-spectrum" in items:  # C(f) only where it is used
        eta = scene.hypotheses.magnet_loss_factor
        for mr in magnets:
            chains[mr.name] = (mr.setup, dynamic_substrate(mr.setup, mr.solution.compliance, f_complex))
            damped[mr.name] = dynamic_substrate(mr.setup, mr.solution.compliance, f_chain, loss_factor=eta)
    cbands, cbands_by_plane, spectra = {}, {}, {}
    with _timed(timings, "complex_bands", lattice=True):
        if "complex-bands" in items:
            _progress("complex bands", progress)
            # per plane, so the report can tell them apart (the planes decouple: nothing is lost)
            cbands_by_plane = {name: {p: complex_bands(s, f_complex, substrate=sub, planes=[p]) for p in planes}
                               for name, (s, sub) in chains.items()}
            cbands = {name: _all_planes(by) for name, by in cbands_by_plane.items()}
    with _timed(timings, "chain", lattice=True):
        if "chain-spectrum" in items:
            _progress("finite-chain spectra", progress)
            ch = scene.chain
            # the drive excites only its own plane (the planes decouple): solve that one alone
            drive_plane = "horizontal" if ch.drive == "z" else "sagittal"
            spectra = {name: [finite_chain_spectrum(s, n, f_chain, drive=ch.drive, loss_factor=ch.loss_factor,
                                                    substrate=damped[name], planes=[drive_plane],
                                                    drive_kind=ch.drive_kind)
                              for n in ch.beads]
                       for name, (s, _) in chains.items()}
    return cbands, cbands_by_plane, spectra


def _all_planes(by_plane: dict) -> ComplexBands:
    """The roots of every plane at each frequency, as one ComplexBands (the planes share the grid)."""
    parts = list(by_plane.values())
    k = [np.concatenate([p.k[i] for p in parts]) for i in range(parts[0].f_Hz.size)]
    return ComplexBands(parts[0].f_Hz, k, parts[0].lattice_constant)


def _table(scene: Scene, magnets: list, extra: list) -> SubstrateTable:
    """Substrate-stiffness table rows (``femgran table`` columns) from the solved magnets."""
    t = scene.table
    f = tuple(np.linspace(0.0, scene.study.f_range_Hz[1], t.n_frequencies).tolist()) if t.n_frequencies > 1 else (0.0,)
    sols = list(extra) if extra else [mr.solution for mr in magnets]
    mat = scene.magnets[0].material if scene.magnets else NDFEB
    setup = setup_for(scene, mat)
    forces = t.forces_N or (scene.contacts.F_N,)
    rows = []
    for sol in sols:
        sweep = SweepSpec(diameters=(sol.spec.diameter,), heights=(sol.spec.height,), forces=tuple(forces),
                          shear_models=t.shear_models, frequencies=f, setup=setup, magnet=mat,
                          elastic_length=scene.contacts.lambda_um * 1e-6, Kt_S_value=scene.contacts.Kt_S_N_per_m)
        rows += table_rows(sol, sweep)
    return SubstrateTable(tuple(TABLE_COLUMNS), rows)
