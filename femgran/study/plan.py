"""The planner: from a scene, the minimal computations.

:func:`plan_scene` turns a :class:`~femgran.study.scene.Scene` into a :class:`Plan`: the
finite-element jobs (each solved magnet, its coarser twin for the error estimate,
the points of the (D, H) map, extra table geometries), each named by the hash of
the inputs that define it and marked *reuse* when the user cache holds it, and the
lattice steps that follow. Nothing heavy is imported to plan: a rigid-substrate
scene never imports gmsh, scikit-fem or pyvista, and a one-plane scene solves only
that plane. Magnet modes are computed up to ``cutoff_factor`` times the highest
frequency the scene needs (its frequency range, or the top of the rigid chain's
bands for the coupled dispersion).

:func:`femgran.study.run.run_study` executes the plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._cache import ResultCache, result_key
from ..coupling import coupled_cell
from ..fem.geometry import default_mesh_size
from ..fem.magnet import MagnetSpec
from ..fem.solution import coarse_spec, magnet_inputs
from ..lattice import ChainSetup, paper_setup, solve_frequencies
from ..limits import SECONDS_PER_FEM_SOLVE, check_budget
from ..materials import NDFEB
from .scene import COMPUTE_ITEMS, MagnetEntry, Scene, short_height_mm

__all__ = ["FemJob", "Plan", "plan_scene", "check_plan_budget", "setup_for", "sweep_specs", "sweep_label", "CALIBRATION_RTOL",
           "convention_fields", "joint_specs", "joint_label", "joint_force_heights", "Solutions"]

#: Relative tolerance of a sweep magnet's f_flex1 calibration.
CALIBRATION_RTOL = 2e-4


# ----------------------------------------------------------------------------- the plan


@dataclass(frozen=True)
class FemJob:
    """One finite-element solve of the plan.

    ``role`` is ``magnet`` (the solved magnet), ``error`` (the same magnet on a
    coarser mesh), ``map`` (a point of the (D, H) map), ``map-check`` (a scene
    magnet on the map's mesh, giving the map's error), ``sweep`` (a scene magnet at
    one diameter and support of the hypotheses' sweep, its height recalibrated when
    ``calibrate_Hz`` > 0), ``joint`` (a (D, H, support) point of the joint test's grid) or ``table``
    (a table geometry).
    """

    role: str
    label: str
    spec: MagnetSpec
    f_cutoff_Hz: float
    min_modes: int
    reduce: bool
    key: str
    cached: bool
    calibrate_Hz: float = 0.0  # > 0: the height is recalibrated to this f_flex1 (spec.height is the start)
    convention: str = ""  # a paper-convention search (role "convention"): its variant
    magnet: str = ""  # the scene magnet it solves (roles magnet, error, map-check, sweep)
    method: str = "3d"  # solve_magnet's method ("axisymmetric": by harmonics on the section)

    @property
    def mesh_size(self) -> float:
        """Its element size [m]: the 3D mesh's, or the section's largest side when solved by harmonics."""
        if self.method == "axisymmetric":
            from ..fem.solution import section_size

            return section_size(self.spec)
        return self.spec.cylinder().mesh_size

    @property
    def kind(self) -> str:
        """The cache kind of its result."""
        return "convention-solution" if self.convention else "magnet-solution"

    def describe(self) -> str:
        """One line of ``femgran run --dry-run``: reuse or compute, role, label, geometry, mesh, modes."""
        s = self.spec
        what = f"modes to {self.f_cutoff_Hz / 1e3:.1f} kHz" if self.f_cutoff_Hz > 0 else f"{self.min_modes} modes"
        if self.convention:
            return (f"{'reuse  ' if self.cached else 'compute'}  {self.role:<9} {self.label:<18} the (D, H) at which "
                    f"'{self.convention}' gives both paper frequencies, then its bare magnets ({what})")
        height = (f"H calibrated to f_flex1 = {self.calibrate_Hz:g} Hz from {s.height * 1e3:.4g} mm"
                  if self.calibrate_Hz > 0 else f"H {s.height * 1e3:g} mm")
        mesh = (f"by harmonics, section h {self.mesh_size * 1e3:.3g} mm" if self.method == "axisymmetric"
                else f"h {s.cylinder().mesh_size * 1e3:.3g} mm")
        return (f"{'reuse  ' if self.cached else 'compute'}  {self.role:<9} {self.label:<18} "
                f"D {s.diameter * 1e3:g} mm, {height}, {mesh}, "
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


def setup_for(scene: Scene, magnet_material=None, F_N: float | None = None, shear_model: str | None = None,
              lambda_um: float | None = None, F0_N: float | None = None) -> ChainSetup:
    """The rigid-substrate chain of a scene: bead-magnet force ``F_N`` and bead-bead force ``F0_N`` (default the
    [contacts] ones), shear model ``shear_model`` (``hertz`` or ``rough``, with ``lambda_um``; default the
    ``[contacts]`` ones)."""
    c = scene.contacts
    given = shear_model is not None
    model = shear_model if given else ("hertz" if c.shear_model == "value" else c.shear_model)
    return paper_setup(F0=c.F0_N if F0_N is None else F0_N, F=c.F_N if F_N is None else F_N, bead_diameter=scene.beads.diameter_mm * 1e-3,
                       bead=scene.beads.material, magnet=magnet_material or NDFEB, p=scene.beads.p,
                       shear_model=model, elastic_length=(c.lambda_um if lambda_um is None else lambda_um) * 1e-6,
                       Kt_S=c.Kt_S_N_per_m if not given and c.shear_model == "value" else None)


def _items(scene: Scene) -> tuple:
    items = set(scene.study.compute)
    if "hypothesis" in items:  # DESIGN §6: the hypothesis study shows all of these
        items |= {"magnet-modes", "compliance", "dispersion", "coupled-dispersion", "chain-spectrum"}
    if items & {"chain-spectrum", "complex-bands"}:  # their figures shade the predicted gaps
        items.add("dispersion")
    return tuple(i for i in COMPUTE_ITEMS if i in items)


def _magnet_spec(scene: Scene, m: MagnetEntry, **changes) -> MagnetSpec:
    fields = dict(diameter=m.diameter_mm * 1e-3, height=m.height_mm * 1e-3, material=m.material,
                  support=m.support, glue_thickness=m.glue_thickness_um * 1e-6,
                  element_order=scene.mesh.order, resolution=scene.mesh.resolution)
    fields.update(changes)
    return MagnetSpec(**fields)


def _top_band_Hz(scene: Scene) -> float:
    """Highest rigid-substrate band frequency (over all planes) of the scene's chain."""
    setup = setup_for(scene)
    k = np.linspace(0.0, math.pi / setup.lattice_constant, 65)
    freqs = solve_frequencies(coupled_cell(setup, None), k, planes=scene.study.planes)
    return max(float(f.max()) for f in freqs.values())


def check_plan_budget(plan: Plan, workers: int | None = None, force: bool = False) -> None:
    """A ValueError (before any work) when the plan's FEM solves are estimated beyond this machine.

    Each job still to compute is checked against :data:`femgran.limits.MAX_DOF` (from its mesh size; a section
    solve against the memory budget, :func:`~femgran.fem.axisymmetric.estimated_section_bytes`),
    and all of them together against the time budget at :data:`femgran.limits.SECONDS_PER_FEM_SOLVE`
    per solve on ``workers`` processes (:func:`femgran.limits.check_budget`); ``force`` skips both.
    """
    import os

    todo = [j for j in plan.fem_jobs if not j.cached]
    for j in todo:
        if j.method == "axisymmetric":  # the section's own size (its memory, not the 3D mesh's DOF)
            from ..fem.axisymmetric import estimated_section_bytes

            check_budget(f"the {j.role} magnet {j.label}", nbytes=estimated_section_bytes(j.spec), force=force,
                         hint='[mesh] resolution = "default"')
        else:
            check_budget(f"the {j.role} magnet {j.label}", dofs=j.spec.estimated_dofs(), force=force,
                         hint="a coarser [mesh] size_mm")
    n = len({j.key for j in todo})
    cores = max(1, min(workers or os.cpu_count() or 1, n or 1))
    check_budget(f"{plan.scene.source}: {n} FEM solves", seconds=n * SECONDS_PER_FEM_SOLVE / cores, force=force,
                 hint="fewer magnets, diameters or conventions")


def plan_scene(scene: Scene, cache=None) -> Plan:
    """The minimal work for ``scene``; ``cache``: a :class:`~femgran._cache.ResultCache` (default: the user's)."""
    cache = cache if cache is not None else ResultCache()
    items = _items(scene)
    planes = scene.study.planes
    f_hi = scene.study.f_range_Hz[1]
    f_need = f_hi
    if "coupled-dispersion" in items:
        f_need = max(f_need, _top_band_Hz(scene))
    cutoff = scene.mesh.cutoff_factor * f_need
    jobs = []

    def job(role, label, spec, f_cut, min_modes, reduce, calibrate_Hz=0.0, magnet="", method="3d"):
        inputs = magnet_inputs(spec, f_cut, min_modes, reduce, method)
        if calibrate_Hz > 0:
            inputs.update(calibrate_Hz=float(calibrate_Hz), calibrate_rtol=CALIBRATION_RTOL)
        key = result_key("magnet-solution", inputs)
        jobs.append(FemJob(role, label, spec, f_cut, min_modes, reduce, key, cache.has("magnet-solution", key),
                           float(calibrate_Hz), magnet=magnet, method=method))

    uses_magnets = scene.uses_fem and scene.magnets
    if uses_magnets:
        for m in scene.magnets:
            spec = _magnet_spec(scene, m)
            job("magnet", m.name, spec, cutoff, 4, "coupled-dispersion" in items, magnet=m.name)
            if "magnet-modes" in items or "compliance" in items or "hypothesis" in items:
                job("error", m.name, coarse_spec(spec, scene.mesh.error_factor), 0.0, 4, False, magnet=m.name)
    if "hypothesis" in items and scene.map.enabled:
        fac = scene.map.mesh_factor
        for D in scene.map.diameters_mm:
            for H in scene.map.heights_mm:
                h = fac * default_mesh_size(D * 1e-3, H * 1e-3, scene.mesh.resolution == "fine")
                job("map", f"D{D:g}-H{H:g}", _magnet_spec(scene, scene.magnets[0], diameter=D * 1e-3,
                                                          height=H * 1e-3, mesh_size=h), 0.0, 4, False)
        for m in scene.magnets:
            spec = _magnet_spec(scene, m)
            h = fac * default_mesh_size(spec.diameter, spec.height, scene.mesh.resolution == "fine")
            job("map-check", m.name, _magnet_spec(scene, m, mesh_size=h), 0.0, 4, False, magnet=m.name)
    if "hypothesis" in items and uses_magnets:
        for m, D, support, spec, target in sweep_specs(scene):
            job("sweep", sweep_label(m.name, D, support), spec, cutoff, 4, True, target, magnet=m.name,
                method=scene.mesh.search_method)
        for spec in joint_specs(scene):
            job("joint", joint_label(spec), spec, cutoff, 4, True, method=scene.mesh.search_method)
        for variant in scene.hypotheses.conventions:
            inputs = {"variant": variant, "f_cutoff_Hz": cutoff, "short_mesh_factor": scene.hypotheses.short_mesh_factor,
                      "spec": convention_fields(scene), "version": CONVENTION_VERSION}
            method = scene.mesh.search_method
            if method != "3d":  # the keys of 3D conventions are those from before the method existed
                from ..fem.section_interface import section_key

                inputs.update(method=method, section=section_key(_magnet_spec(scene, scene.magnets[0])))
            key = result_key("convention-solution", inputs)
            jobs.append(FemJob("convention", variant, _magnet_spec(scene, scene.magnets[0]), cutoff, 4, True, key,
                               cache.has("convention-solution", key), 0.0, variant, method=method))
    if "substrate-table" in items and scene.table.diameters_mm is not None:
        base = scene.magnets[0] if scene.magnets else None
        for D in scene.table.diameters_mm:
            for H in scene.table.heights_mm:
                m = base or MagnetEntry(name="table", diameter_mm=D, height_mm=H)
                job("table", f"D{D:g}-H{H:g}", _magnet_spec(scene, m, diameter=D * 1e-3, height=H * 1e-3),
                    scene.mesh.cutoff_factor * f_hi, 4, False)
    # the heaviest solves first, so two workers finish together
    jobs.sort(key=lambda j: -_cost(j))

    steps = ["contact stiffnesses (Hertz-Mindlin)"]
    forced = [m.name for m in scene.magnets if m.F_N == "magnetic"] if uses_magnets else []
    arrays = [m for m in scene.magnets if m.F_N == "magnetic-array"] if uses_magnets else []
    for m in arrays:
        steps.append(f"F and F0 of a {m.array_beads}-bead chain on {m.polarity} {m.name} magnets (3D array "
                     f"magnetostatics), used as magnet {m.name}'s F and its chain's F0")
    if forced or ("hypothesis" in items and uses_magnets):
        steps.append("bead-magnet pull by magnetostatics for " + ", ".join(m.name for m in scene.magnets)
                     + (f" (used as F for {', '.join(forced)})" if forced else " (reported; F from the scene)"))
    if "dispersion" in items:
        steps.append(f"rigid-substrate dispersion, {', '.join(planes)} ({scene.study.nk} k-points)")
    if "hypothesis" in items:
        steps.append(f"fit K̃_S to the measured {scene.study.measured_gap_edge_Hz:g} Hz; gap edges Hertz/rough on "
                     "rigid and FEM magnets; verdicts" + ("; (D, H) map" if scene.map.enabled else ""))
        steps.append("hypothesis test: H0-H3 fitted to the lower edge and judged on every observable, over the "
                     "unknowns; H1 with each convention of the paper's FEM")
        if scene.joint.enabled and uses_magnets:
            js = scene.joint
            steps.append(f"array forces F, F0 ({js.array_beads} beads, level {js.force_level:g}) over D "
                         f"{list(js.diameters_mm)} mm x H {list(joint_force_heights(scene))} mm, "
                         f"{' and '.join(js.polarities)} polarity (cached)")
            steps.append("joint test: H0-H3 judged on every measurement (F, F0, edge, dip, gap count, short magnets) "
                         "over D, H, polarity, support and drive jointly")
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


def _mm(x_m: float) -> float:
    """A length [m] as the millimetres of a lookup key (rounded: keys never carry round-off)."""
    return round(x_m * 1e3, 9)


@dataclass(frozen=True, eq=False)
class Solutions:
    """A run's solved magnets, looked up by what each job is — a magnet's name, a (D, H) point, a
    (magnet, D, support) of the sweep, a convention — never by a label rebuilt from rounded numbers.

    Built from the plan's jobs and their results (:meth:`from_plan`); each accessor returns the
    solution or None when the plan had no such job.
    """

    jobs: tuple  # ((FemJob, solution), ...) in plan order

    @classmethod
    def from_plan(cls, plan: Plan, by_key: dict) -> "Solutions":
        """The plan's jobs paired with ``by_key[job.key]``."""
        return cls(tuple((j, by_key[j.key]) for j in plan.fem_jobs))

    def content(self) -> tuple:
        """What the solutions are, for a memo key (:func:`femgran._codec.memo_key`): each job's cache key and its
        solution — not whether the plan found it cached, which a cold run and the warm one after it differ in."""
        return tuple((j.key, sol) for j, sol in self.jobs)

    def _find(self, role: str, match) -> object:
        return next((sol for j, sol in self.jobs if j.role == role and match(j)), None)

    def has(self, role: str) -> bool:
        """Whether the plan had any job of ``role``."""
        return any(j.role == role for j, _ in self.jobs)

    def magnet(self, name: str):
        """The scene magnet ``name`` (role ``magnet``)."""
        return self._find("magnet", lambda j: j.magnet == name)

    def error(self, name: str):
        """The same magnet on the coarser mesh of the error estimate (role ``error``)."""
        return self._find("error", lambda j: j.magnet == name)

    def map_point(self, D_mm: float, H_mm: float):
        """The (D, H) map's magnet (role ``map``)."""
        return self._find("map", lambda j: (_mm(j.spec.diameter), _mm(j.spec.height)) == (round(D_mm, 9),
                                                                                          round(H_mm, 9)))

    def map_check(self, name: str):
        """The scene magnet ``name`` on the map's mesh (role ``map-check``)."""
        return self._find("map-check", lambda j: j.magnet == name)

    def sweep(self, name: str, D_mm: float, support: str):
        """The sweep's magnet ``name`` at diameter ``D_mm`` and ``support`` (role ``sweep``)."""
        return self._find("sweep", lambda j: (j.magnet, _mm(j.spec.diameter), j.spec.support)
                          == (name, round(D_mm, 9), support))

    def conventions(self) -> dict:
        """{variant: ConventionSolution} of the paper-convention searches, in plan order."""
        return {j.convention: sol for j, sol in self.jobs if j.role == "convention"}

    def table(self) -> list:
        """The extra table geometries' solutions, in plan order."""
        return [sol for j, sol in self.jobs if j.role == "table"]

    def joint(self) -> dict:
        """{(D [mm], H [mm], support): solution} of the joint test's grid."""
        return {(_mm(j.spec.diameter), _mm(j.spec.height), j.spec.support): sol
                for j, sol in self.jobs if j.role == "joint"}


#: Bumped when what a convention job computes changes (its cache entries are then recomputed).
CONVENTION_VERSION = 1


def convention_fields(scene: Scene) -> dict:
    """MagnetSpec fields of the scene that the convention search and its bare magnets use."""
    m = scene.magnets[0]
    return {"element_order": scene.mesh.order, "resolution": scene.mesh.resolution,
            "material": m.material}


def joint_label(spec: MagnetSpec) -> str:
    """The label of a joint-grid job: diameter, height, support."""
    return f"D{spec.diameter * 1e3:g}-H{spec.height * 1e3:g}-{spec.support}"


def joint_force_heights(scene: Scene) -> tuple:
    """The heights of the joint test's array-force grid [mm]: ``force_heights_mm`` and the short magnets'."""
    return tuple(sorted(set(scene.joint.force_heights_mm) | {short_height_mm(scene)}))


def joint_specs(scene: Scene) -> list:
    """The FEM magnets of the joint test: every D x (tall heights and the short height) x support, meshed
    ``mesh_factor`` times coarser than the default (their two-level error is the map's kind of estimate)."""
    js = scene.joint
    if not js.enabled or not scene.magnets:
        return []
    tall = scene.magnets[0]
    out = []
    for D in js.diameters_mm:
        for H in sorted(set(js.heights_mm) | {short_height_mm(scene)}):
            h = js.mesh_factor * default_mesh_size(D * 1e-3, H * 1e-3, scene.mesh.resolution == "fine")
            for support in js.supports:
                out.append(_magnet_spec(scene, tall, diameter=D * 1e-3, height=H * 1e-3, support=support,
                                        mesh_size=h))
    return out


def sweep_label(name: str, D_mm: float, support: str) -> str:
    """The label of a sweep job: magnet, diameter, support."""
    return f"{name}-D{D_mm:g}-{support}"


def sweep_specs(scene: Scene) -> list:
    """(magnet entry, D [mm], support, MagnetSpec, calibration target [Hz] or 0) of the hypotheses' D sweep.

    A magnet with ``sweep_height = "calibrated"`` starts from its scene height scaled by
    sqrt(D / D_scene) (a slender cantilever keeps f_flex1 so) and is recalibrated to its
    ``paper_f_flex1_Hz``; a fixed-height magnet keeps its height, meshed
    ``short_mesh_factor`` times coarser than the default (its compliance matters little:
    it is the stiff one).
    """
    hs = scene.hypotheses
    out = []
    for m in scene.magnets:
        for support in hs.supports:
            for D in hs.diameters_mm:
                if m.sweep_height == "calibrated":
                    H = m.height_mm * math.sqrt(D / m.diameter_mm)
                    spec = _magnet_spec(scene, m, diameter=D * 1e-3, height=H * 1e-3, support=support)
                    out.append((m, D, support, spec, m.paper_f_flex1_Hz))
                else:
                    h = hs.short_mesh_factor * default_mesh_size(D * 1e-3, m.height_mm * 1e-3,
                                                                 scene.mesh.resolution == "fine")
                    spec = _magnet_spec(scene, m, diameter=D * 1e-3, support=support, mesh_size=h)
                    out.append((m, D, support, spec, 0.0))
    return out


def _cost(job: FemJob) -> float:
    s = job.spec
    h = s.cylinder().mesh_size
    if job.convention:  # a search of 2-5 solves of a 4 mm disc up to 20 mm wide, then two magnets
        return 4e4
    if job.method == "axisymmetric":  # a 2D section: a fraction of a second whatever the shape
        return 10.0 * (3 if job.calibrate_Hz else 1)
    return s.diameter**2 * s.height / h**3 * (3 if job.f_cutoff_Hz > 0 else 1) * (3 if job.calibrate_Hz else 1)
