"""A solved magnet, small enough to cache: modes table, interface compliance, reduction.

The study (``femgran run``) needs, per magnet, its first flexural frequency, the
static and dynamic compliance at the contact point and the reduced magnet of the
coupled cell; none of these needs the mode shapes once computed, so a
:class:`MagnetSolution` keeps arrays of size (modes x 4) only and is cached in
kilobytes, as numbers (:meth:`MagnetSolution.to_record`). :func:`solve_magnet` runs anywhere (a worker process included).
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from ..errors import ComputationError
from ..materials import Material
from .compliance import InterfaceCompliance, interface_compliance
from .magnet import TOP_FIELDS, MagnetSpec, build_magnet
from .modes import solve_modes, solve_modes_up_to
from .reduction import ReducedMagnet, reduce_magnet

__all__ = ["MagnetSolution", "METHODS", "solve_magnet", "section_size", "solve_calibrated", "magnet_inputs", "coarse_spec", "two_level_error"]


@dataclass(frozen=True, eq=False)
class MagnetSolution:
    """What the study keeps of a solved magnet (SI units).

    Attributes
    ----------
    spec : MagnetSpec
    mesh_size : float
        Element size h [m] of the solve.
    ndof : int
    frequencies : ndarray, shape (m,)
        Computed natural frequencies [Hz], ascending (all modes solved, up to the cut-off).
    kinds, polarisation : tuple of str
        Classification of each mode (``flexural``/``torsional``/``axial``/...; ``x``/``z``/``""``).
    f_flex1_Hz : float
        Lowest flexural frequency.
    compliance : femgran.fem.compliance.InterfaceCompliance
        Face compliance (static, second-order static term, modal gains), without its operator.
    reduced : femgran.fem.reduction.ReducedMagnet or None
        The magnet reduced to its interface with every computed mode (None if not asked).
    f_cutoff_Hz : float
        Modes were computed at least up to this frequency.
    wall_s : float
    method : str
        ``3d`` or ``axisymmetric`` (:mod:`femgran.fem.section_interface`: ``mesh_size`` is then the section's
        largest element side, ``ndof`` its DOF).
    """

    spec: MagnetSpec
    mesh_size: float
    ndof: int
    frequencies: np.ndarray
    kinds: tuple
    polarisation: tuple
    f_flex1_Hz: float
    compliance: InterfaceCompliance
    reduced: ReducedMagnet | None
    f_cutoff_Hz: float
    wall_s: float
    #: "3d" (the tetrahedral model) or "axisymmetric" (circumferential harmonics on the section)
    method: str = "3d"

    @property
    def lateral_compliance(self) -> float:
        """Static lateral compliance at the contact point [m/N]."""
        return float(self.compliance.diagonal(self.compliance.matrix)["lateral_m_per_N"])

    def to_record(self) -> tuple[dict, dict]:
        """(arrays, JSON-able dict): the solution as numbers, for the cache (no pickles)."""
        ic, red = self.compliance, self.reduced
        arrays = {"frequencies": self.frequencies, "static": ic.static, "static2": ic.static2, "omega": ic.omega,
                  "gains": ic.gains, "halfspace": ic.halfspace}
        meta = {"spec": asdict(self.spec), "mesh_size": self.mesh_size, "ndof": self.ndof, "kinds": list(self.kinds),
                "polarisation": list(self.polarisation), "f_flex1_Hz": self.f_flex1_Hz,
                "definition": ic.definition, "patch_radius": ic.patch_radius, "f_cutoff_Hz": self.f_cutoff_Hz,
                "wall_s": self.wall_s, "method": self.method, "reduced_planes": None if red is None else list(red.planes)}
        if red is not None:
            arrays.update(red_omega=red.omega, red_gains=red.gains, red_residual=red.residual, red_static=red.static)
        return arrays, meta

    def check(self) -> "MagnetSolution":
        """``self``, or a ValueError naming the first field outside its shape or physical range.

        Run on every solution read from the cache: an entry that is valid npz but holds NaN
        frequencies, a gains array of the wrong shape or a negative compliance is refused.
        """
        f = np.asarray(self.frequencies, dtype=float)
        if f.ndim != 1 or not np.all(np.isfinite(f)) or (f.size and f.min() < -1e-6 * max(f.max(), 1.0)):
            raise ValueError("frequencies must be a finite, non-negative list")
        if f.size > 1 and np.any(np.diff(f) < -1e-9 * f.max()):
            raise ValueError("frequencies must be ascending")
        if not (isinstance(self.ndof, int) and self.ndof > 0) or len(self.kinds) != f.size:
            raise ValueError("ndof must be > 0 and every frequency have its kind")
        if self.f_flex1_Hz is not None and not (math.isfinite(self.f_flex1_Hz) and self.f_flex1_Hz > 0):
            raise ValueError(f"f_flex1_Hz must be finite and > 0, got {self.f_flex1_Hz!r}")
        ic = self.compliance
        for name, a, shape in (("static", ic.static, (4, 4)), ("static2", ic.static2, (4, 4)),
                               ("halfspace", ic.halfspace, (4, 4)), ("omega", ic.omega, (ic.omega.size,)),
                               ("gains", ic.gains, (ic.omega.size, 4))):
            a = np.asarray(a)
            if a.shape != shape or not np.all(np.isfinite(a)):
                raise ValueError(f"compliance {name} must be finite of shape {shape}, got {a.shape}")
        if np.any(np.diag(ic.static) < 0) or np.any(ic.omega <= 0):
            raise ValueError("compliance must have a non-negative diagonal and modes at omega > 0")
        red = self.reduced
        if red is not None:
            m = np.asarray(red.omega).size
            for name, a, shape in (("omega", red.omega, (m,)), ("gains", red.gains, (m, 4)),
                                   ("residual", red.residual, (4,)), ("static", red.static, (4,))):
                a = np.asarray(a)
                if a.shape != shape or not np.all(np.isfinite(a)):
                    raise ValueError(f"reduced {name} must be finite of shape {shape}, got {a.shape}")
            if np.any(np.asarray(red.omega) <= 0):
                raise ValueError("reduced modes must have omega > 0")
        return self

    @classmethod
    def from_record(cls, arrays: dict, meta: dict) -> "MagnetSolution":
        """The solution of :meth:`to_record`'s output (a KeyError or TypeError if it is not one)."""
        spec = dict(meta["spec"])
        spec["material"], spec["glue"] = Material(**spec["material"]), Material(**spec["glue"])
        if "bead" in spec:
            spec["bead"] = Material(**spec["bead"])
        ic = InterfaceCompliance(meta["definition"], arrays["static"], arrays["static2"], arrays["omega"],
                                 arrays["gains"], meta["patch_radius"], arrays["halfspace"])
        red = None
        if meta["reduced_planes"] is not None:
            red = ReducedMagnet(arrays["red_omega"], arrays["red_gains"], tuple(meta["reduced_planes"]),
                                arrays["red_residual"], arrays["red_static"])
        return cls(spec=MagnetSpec(**spec), mesh_size=meta["mesh_size"], ndof=meta["ndof"],
                   frequencies=arrays["frequencies"], kinds=tuple(meta["kinds"]),
                   polarisation=tuple(meta["polarisation"]), f_flex1_Hz=meta["f_flex1_Hz"], compliance=ic,
                   reduced=red, f_cutoff_Hz=meta["f_cutoff_Hz"], wall_s=meta["wall_s"],
                   method=meta.get("method", "3d"))


def magnet_inputs(spec: MagnetSpec, f_cutoff_Hz: float, min_modes: int, reduce: bool, method: str = "3d") -> dict:
    """The inputs that define a solution (its cache key): mesh key, materials, order, cut-off (and the method
    when it is not the 3D model's, whose keys are those from before the axisymmetric method existed)."""
    fields = asdict(spec)
    if spec.top == "free":  # the keys of bare magnets are those from before the top variants existed
        for k in TOP_FIELDS:
            fields.pop(k)
    out = {"mesh": spec.cylinder().key(), "spec": fields, "f_cutoff_Hz": float(f_cutoff_Hz),
           "min_modes": int(min_modes), "reduce": bool(reduce)}
    if method != "3d":
        from .section_interface import section_key

        out.update(method=method, section=section_key(spec))
    return out


def coarse_spec(spec: MagnetSpec, factor: float = 1.5) -> MagnetSpec:
    """The same magnet meshed ``factor`` times coarser (for two-level error estimates)."""
    return replace(spec, mesh_size=factor * spec.cylinder().mesh_size)


#: solve_magnet's methods: the 3D tetrahedral model, or circumferential harmonics on the section (a bare magnet)
METHODS = ("3d", "axisymmetric")


def solve_magnet(spec: MagnetSpec, f_cutoff_Hz: float = 0.0, *, min_modes: int = 4, reduce: bool = True,
                 n_modes: int | None = None, reduce_cutoff_Hz: float | None = None,
                 backend: str = "auto", method: str = "3d") -> MagnetSolution:
    """Mesh, assemble and solve a magnet: modes up to ``f_cutoff_Hz`` (at least ``min_modes``).

    Modes are classified (degenerate pairs rotated to clean x/z polarisations); the
    face compliance sums the exact eigenpairs, and with ``reduce`` the reduced magnet
    keeps every computed elastic mode, or the first ``n_modes``, or those below
    ``reduce_cutoff_Hz``.

    This is the one path from a magnet spec to its solved modes, compliance and
    reduction (the study, the substrate tables and the CLI's coupled commands use it).
    ``method="axisymmetric"`` solves a bare magnet (free top, clamped or glue) by circumferential harmonics
    on its section (:func:`~femgran.fem.section_interface.section_interface`; ``backend`` is then the
    section's own, :data:`~femgran.fem.axisymmetric.SECTION_BACKEND`): the same compliance and reduced magnet,
    1.2-12x faster than the 3D meshes the study used and 7-220x more accurate (docs/validation.md).

    Raises
    ------
    ValueError
        For an unknown method, a cut-off that is not a finite frequency >= 0, or a spec the axisymmetric
        method does not solve.
    ComputationError
        If no flexural mode is among the computed ones.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if isinstance(f_cutoff_Hz, bool) or not (isinstance(f_cutoff_Hz, numbers.Real) and math.isfinite(f_cutoff_Hz)
                                                and f_cutoff_Hz >= 0):
        raise ValueError(f"modal cut-off must be a finite frequency >= 0 Hz (0: the min_modes lowest), "
                         f"got {f_cutoff_Hz!r}")
    if method == "axisymmetric":
        return _solve_by_harmonics(spec, f_cutoff_Hz, min_modes, reduce, n_modes, reduce_cutoff_Hz)
    t0 = time.perf_counter()
    model, _ = build_magnet(spec)
    if f_cutoff_Hz > 0:
        modes = solve_modes_up_to(model, f_cutoff_Hz, start=max(min_modes, 8), backend=backend)
    else:
        modes = solve_modes(model, min_modes, backend=backend)
    try:
        f1 = modes.first_flexural_Hz()
    except ComputationError as exc:
        raise ComputationError(f"{exc} of the magnet D = {spec.diameter * 1e3:g} mm, "
                               f"H = {spec.height * 1e3:g} mm") from None
    ic = interface_compliance(model, modes, backend=backend)
    red = reduce_magnet(ic, modes, n_modes=n_modes, f_cutoff_Hz=reduce_cutoff_Hz) if reduce else None
    return MagnetSolution(spec=spec, mesh_size=spec.cylinder().mesh_size, ndof=model.ndof,
                          frequencies=np.asarray(modes.frequencies), kinds=tuple(modes.kinds),
                          polarisation=tuple(p or "" for p in modes.polarisation), f_flex1_Hz=f1,
                          compliance=replace(ic, operator=None), reduced=red, f_cutoff_Hz=float(f_cutoff_Hz),
                          wall_s=time.perf_counter() - t0)


def _solve_by_harmonics(spec: MagnetSpec, f_cutoff_Hz: float, min_modes: int, reduce: bool,
                        n_modes: int | None, reduce_cutoff_Hz: float | None) -> MagnetSolution:
    """:func:`solve_magnet` by the axisymmetric method."""
    from .section_interface import section_interface

    si = section_interface(spec, f_cutoff_Hz, min_modes=min_modes)
    ic = InterfaceCompliance("face", si.static, si.static2, si.omega, si.gains, None, np.zeros((4, 4)))
    red = None
    if reduce:
        keep = np.arange(si.omega.size)
        if reduce_cutoff_Hz is not None:
            keep = keep[si.omega[keep] <= 2 * math.pi * reduce_cutoff_Hz]
        if n_modes is not None:
            keep = keep[:n_modes]
        gains = si.gains[keep]
        C0 = np.diag(si.static).copy()
        red = ReducedMagnet(si.omega[keep], gains, tuple(si.planes[i] for i in keep),
                            C0 - np.einsum("ma,m->a", gains**2, 1.0 / si.omega[keep] ** 2), C0)
    return MagnetSolution(spec=spec, mesh_size=section_size(spec), ndof=si.ndof, frequencies=si.frequencies, kinds=si.kinds,
                          polarisation=si.polarisation, f_flex1_Hz=si.f_flex1_Hz, compliance=ic, reduced=red,
                          f_cutoff_Hz=float(f_cutoff_Hz), wall_s=si.wall_s, method="axisymmetric")


def section_size(spec: MagnetSpec) -> float:
    """The largest element side [m] of a spec's section as ``method="axisymmetric"`` solves it."""
    from .axisymmetric import section_mesh

    tg = spec.glue_thickness if spec.support == "glue" else 0.0
    mesh = section_mesh(spec.diameter, spec.height, tg, loaded_top=True)
    return float(max(np.diff(mesh.r).max(), np.diff(mesh.z).max()))


def solve_calibrated(spec: MagnetSpec, target_f_Hz: float, f_cutoff_Hz: float = 0.0, *, rtol: float = 2e-4,
                     max_iter: int = 10, slope: float = -2.0, min_modes: int = 4, reduce: bool = True,
                     backend: str = "auto", method: str = "3d") -> MagnetSolution:
    """:func:`solve_magnet` at the height whose first flexural frequency is ``target_f_Hz``.

    Secant iterations on log f against log H from ``spec.height`` (the first step
    with ``slope``: f ~ H^-2 for a slender cantilever); every step is a full solve,
    so the last one, within ``rtol`` of the target, is the result (no extra solve).
    A good start (e.g. a calibrated height at a nearby diameter scaled by sqrt(D),
    the slender-beam law at fixed f) converges in two or three solves.

    Raises
    ------
    ValueError
        For a non-positive target.
    ComputationError
        If it has not converged in ``max_iter`` solves, or a step leaves the
        heights a magnet can have.
    """
    target = float(target_f_Hz)
    if not (math.isfinite(target) and target > 0):
        raise ValueError(f"target frequency must be > 0 Hz, got {target_f_Hz!r}")

    def solve(H):
        return solve_magnet(spec.with_height(H), f_cutoff_Hz, min_modes=min_modes, reduce=reduce, backend=backend,
                            method=method)

    H = spec.height
    sol = solve(H)
    for _ in range(max_iter):
        f = sol.f_flex1_Hz
        if abs(f / target - 1) <= rtol:
            return sol
        H_new = H * math.exp(math.log(target / f) / slope)
        if not (math.isfinite(H_new) and 1e-2 < H_new / H < 1e2):
            break
        new = solve(H_new)
        if new.f_flex1_Hz != f:
            slope = (math.log(new.f_flex1_Hz) - math.log(f)) / (math.log(H_new) - math.log(H))
        H, sol = H_new, new
    if abs(sol.f_flex1_Hz / target - 1) <= rtol:
        return sol
    raise ComputationError(f"height calibration to {target:g} Hz did not converge: f_flex1 = "
                           f"{sol.f_flex1_Hz:.6g} Hz at H = {H * 1e3:.6g} mm (D = {spec.diameter * 1e3:g} mm)")


def two_level_error(fine: float, coarse: float, ratio: float, rate: float = 2.0) -> float:
    """Relative discretisation error of ``fine`` from a solve ``ratio`` times coarser.

    Richardson with the observed convergence rate (P2, first flexural mode: 2.2,
    docs/validation.md; 2 is the conservative value): e = |fine - coarse| / (ratio^rate - 1) / |fine|.
    """
    if not (ratio > 1 and rate > 0):
        raise ValueError("two_level_error needs ratio > 1 and rate > 0")
    return abs(fine - coarse) / (ratio**rate - 1) / abs(fine) if fine != 0 else math.inf
