"""What the paper's FEM may have modelled: the (D, H_tall) reproducing both of its frequencies.

The paper reports FEM first flexural frequencies of 3.4 kHz (tall magnet) and
22.7 kHz (4 mm magnet, "same magnetization") and gives no diameter. For one
modelling convention (a *variant*: bare clamped, a glue layer, the bead bonded on
top, the bead as a point mass), :func:`paper_convention` finds the diameter D at
which the 4 mm magnet's f_flex1 is 22.7 kHz (in D 4–20 mm), then the tall
magnet's height at that D with f_flex1 = 3.4 kHz (:func:`~femgran.fem.magnet.calibrate_height`,
same variant).

Root finding: secant steps on log f against log D (f ~ D^a), started from the
Timoshenko cantilever with the bead at its tip
(:func:`~femgran.fem.analytic.tip_body_cantilever_frequency`) and kept inside the
range; when a step leaves the range, the end of the range is solved and, if the
target is still beyond it, the answer is "none in range" (f_flex1 is taken to be
monotonic in D over the range, which the beam model and the solves seen are).
Each f_flex1 (short and tall) is a cached FEM result (kind ``flex1``), so a
repeated search costs no solve. The short magnet is meshed at h = min(1 mm, D/5)
(:data:`SHORT_MESH_SIZE`): at the D found its f_flex1 is within 4e-4 (bead-bonded)
and 1.1e-3 (bead-mass) of the default mesh's, i.e. D to < 0.1 %.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

from .. import paper
from .._cache import ResultCache, result_key
from ..fem.magnet import TOP_FIELDS, MagnetSpec, calibrate_height, first_flexural_frequency

__all__ = ["VARIANTS", "PaperConvention", "paper_convention", "variant_spec", "cached_f_flex1", "by_harmonics",
           "ConventionSolution", "solve_convention"]

#: The short (fixed-height) magnets of the study's sweeps are meshed this much coarser than the default
#: (their compliance matters little to the chain): 2 mm for the 10 x 4 mm magnet, f_flex1 2.6e-3 / 1.7e-3 /
#: 2.9e-3 high (free / bead-bonded / bead-mass; 1.25x: 1.1e-3 / 8.6e-4 / 1.4e-3 for 2.4x the DOF of the sweep).
SHORT_MESH_FACTOR = 2.0

#: The conventions searched, as MagnetSpec fields.
VARIANTS = {
    "clamped": {},
    "glue": {"support": "glue", "glue_thickness": 100e-6},
    "bead-bonded": {"top": "bead-bonded"},
    "bead-mass": {"top": "bead-mass"},
}
#: Diameter range searched [m].
D_RANGE = (4e-3, 20e-3)
#: Element size of the 4 mm magnet in the search [m] (H/4: f_flex1 to a few 1e-3; the default
#: size min(D/5, H/7) would put a D = 20 mm disc at ~4e5 DOF).
SHORT_MESH_SIZE = 1.0e-3


@dataclass(frozen=True)
class PaperConvention:
    """The result of :func:`paper_convention` (SI units).

    Attributes
    ----------
    variant : str
    D : float or None
        Diameter [m] at which the 4 mm magnet has f_flex1 = f_short target (None: none in range).
    H_tall : float or None
        Height [m] of the tall magnet at that D with f_flex1 = the tall target.
    f_short, f_tall : float or None
        The f_flex1 [Hz] reached (the last solves).
    found : bool
    note : str
        What was found, or why not (the f_flex1 range seen).
    solves : int
        FEM solves made, D search and tall calibration (cached ones not counted).
    wall_s : float
    """

    variant: str
    D: float | None
    H_tall: float | None
    f_short: float | None
    f_tall: float | None
    found: bool
    note: str
    solves: int = 0
    wall_s: float = 0.0


def variant_spec(variant: str, diameter: float, height: float, **fields) -> MagnetSpec:
    """The MagnetSpec of a convention ``variant`` (a key of :data:`VARIANTS`)."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {', '.join(VARIANTS)}, got {variant!r}")
    return MagnetSpec(diameter=diameter, height=height, **{**VARIANTS[variant], **fields})


def by_harmonics(spec: MagnetSpec, method: str) -> bool:
    """Whether ``method`` solves this spec by harmonics: "axisymmetric" asked and a bare magnet (free top,
    clamped or glue); a bead on top is no body of revolution's free top, and is solved in 3D."""
    return method == "axisymmetric" and spec.top == "free" and spec.support in ("clamped", "glue")


def cached_f_flex1(spec: MagnetSpec, cache: ResultCache | None = None, method: str = "3d") -> tuple[float, bool]:
    """f_flex1 [Hz] of a spec from the result cache (kind ``flex1``), else solved and stored.

    ``method="axisymmetric"``: a bare magnet's by harmonics on its section
    (:func:`femgran.fem.axisymmetric.first_flexural_frequency`; others stay 3D, :func:`by_harmonics`).
    Returns (f, solved): ``solved`` is False when it came from the cache.
    """
    cache = cache if cache is not None else ResultCache()
    fields = asdict(spec)
    if spec.top == "free":
        for k in TOP_FIELDS:
            fields.pop(k)
    inputs = {"mesh": spec.cylinder().key(), "spec": fields}
    harmonics = by_harmonics(spec, method)
    if harmonics:
        from ..fem.section_interface import section_key

        inputs.update(method="axisymmetric", section=section_key(spec, loaded_top=False))
    key = result_key("flex1", inputs)
    hit = cache.read("flex1", key, _checked_flex1)
    if hit is not None:
        return hit, False
    if harmonics:
        from ..fem.axisymmetric import first_flexural_frequency as section_f_flex1

        f = section_f_flex1(spec)
    else:
        f = first_flexural_frequency(spec)
    cache.store("flex1", key, {}, {"f_flex1_Hz": f})
    return f, True


def _checked_flex1(arrays: dict, meta: dict) -> float:
    """A cached f_flex1 [Hz], or a ValueError unless it is a finite frequency > 0."""
    f = float(meta["f_flex1_Hz"])
    if not (math.isfinite(f) and 0 < f < 1e12):
        raise ValueError(f"f_flex1_Hz {f!r} is not a frequency")
    return f


def _beam_estimate(variant: str, D: float, H: float, spec_fields: dict) -> float:
    """The Timoshenko tip-body cantilever's f_flex1 [Hz] for a variant (the search's predictor)."""
    from ..fem.analytic import tip_body_cantilever_frequency

    spec = variant_spec(variant, D, H, **spec_fields)
    if spec.top == "free":
        return tip_body_cantilever_frequency(D, H, spec.material, 0.0)
    body = spec.bead_body()
    rigid = spec.top == "bead-bonded"
    return tip_body_cantilever_frequency(D, H, spec.material, body.mass, body.inertia[0, 0] if rigid else 0.0,
                                         spec.bead_diameter / 2 if rigid else 0.0)


def paper_convention(variant: str, *, f_short_Hz: float = paper.SHORT_FLEX1_HZ,
                     f_tall_Hz: float = paper.TALL_FLEX1_HZ, short_height: float = paper.SHORT_HEIGHT_M,
                     D_range: tuple[float, float] = D_RANGE, rtol: float = 1e-3, max_solves: int = 10,
                     short_mesh_size: float | None = SHORT_MESH_SIZE, tall_rtol: float = 1e-4,
                     cache: ResultCache | None = None, method: str = "3d", **spec_fields) -> PaperConvention:
    """The (D, H_tall) at which a FEM convention reproduces both paper frequencies, if any.

    Parameters
    ----------
    variant : {"clamped", "glue", "bead-bonded", "bead-mass"}
    f_short_Hz, f_tall_Hz : float
        Targets (the paper's 22.7 kHz for the 4 mm magnet, 3.4 kHz for the tall one).
    short_height : float
        [m].
    D_range : (float, float)
        Diameters searched [m].
    rtol : float
        Relative tolerance on the short magnet's f_flex1.
    max_solves : int
        FEM solves allowed for the D search.
    short_mesh_size : float or None
        Element size of the short magnet's solves [m] (None: the default for each D).
    tall_rtol : float
        Tolerance of the tall magnet's height calibration.
    spec_fields
        Further MagnetSpec fields (element order, material, bond_radius, ...).

    Returns
    -------
    PaperConvention
    """
    t0 = time.perf_counter()
    lo, hi = D_range
    if not (0 < lo < hi):
        raise ValueError(f"D range must satisfy 0 < lo < hi, got {D_range!r}")
    cache = cache if cache is not None else ResultCache()
    solves = 0
    seen: dict[float, float] = {}

    def f_of(D: float) -> float:
        nonlocal solves
        if D not in seen:
            fields = dict(spec_fields)
            if short_mesh_size is not None:
                fields.setdefault("mesh_size", min(short_mesh_size, D / 5))
            seen[D], solved = cached_f_flex1(variant_spec(variant, D, short_height, **fields), cache, method)
            solves += solved
        return seen[D]

    # predictor: the beam model's D for the target, and its local slope d log f / d log D
    def beam(D):
        return _beam_estimate(variant, D, short_height, spec_fields)

    grid = [lo * (hi / lo) ** (i / 24) for i in range(25)]
    fb = [beam(D) for D in grid]
    D = min(grid, key=lambda d: abs(math.log(beam(d) / f_short_Hz)))
    i = grid.index(D)
    j = min(i + 1, 24) if i < 24 else i - 1
    slope = math.log(fb[j] / fb[i]) / math.log(grid[j] / grid[i])
    f = f_of(D)
    D_prev, f_prev = None, None
    note = ""
    found = False
    for _ in range(max_solves):
        if abs(f / f_short_Hz - 1) <= rtol:
            found = True
            break
        if D_prev is not None and f != f_prev:
            slope = math.log(f / f_prev) / math.log(D / D_prev)
        if not (math.isfinite(slope) and abs(slope) > 1e-3):
            note = f"f_flex1 does not change with D near D = {D * 1e3:.3g} mm"
            break
        D_new = D * math.exp(math.log(f_short_Hz / f) / slope)
        D_new = min(max(D_new, lo), hi)
        if D_new == D:  # at an end of the range and the target lies beyond it
            break
        D_prev, f_prev = D, f
        D, f = D_new, f_of(D_new)
    if not found and not note:
        # stopped at an end of the range: solve the other end too, so "none" rests on both ends
        other = hi if D == lo else lo
        f_other = f_of(other)
        if (f_other - f_short_Hz) * (f - f_short_Hz) < 0:
            note = (f"f_flex1 is not monotonic in D over the range ({f / 1e3:.4g} kHz at D = {D * 1e3:.3g} mm, "
                    f"{f_other / 1e3:.4g} kHz at D = {other * 1e3:.3g} mm): not searched further")
    if not found:
        ends = sorted((d, v) for d, v in seen.items())
        span = ", ".join(f"{v / 1e3:.4g} kHz at D = {d * 1e3:.3g} mm" for d, v in ends)
        return PaperConvention(variant, None, None, f, None, False,
                               note or f"no D in {lo * 1e3:g}-{hi * 1e3:g} mm gives {f_short_Hz / 1e3:g} kHz for the "
                                       f"{short_height * 1e3:g} mm magnet (f_flex1 {span})",
                               solves, time.perf_counter() - t0)
    tall_fields = {**VARIANTS[variant], **spec_fields}

    def tall_f(spec: MagnetSpec) -> float:
        nonlocal solves
        f, solved = cached_f_flex1(spec, cache, method)
        solves += solved
        return f

    try:
        H, f_tall = calibrate_height(f_tall_Hz, D, rtol=tall_rtol, f_flex1=tall_f, **tall_fields)
    except ValueError as exc:
        return PaperConvention(variant, D, None, f, None, False, f"D = {D * 1e3:.4g} mm found, tall magnet: {exc}",
                               solves, time.perf_counter() - t0)
    note = (f"D = {D * 1e3:.4g} mm: {short_height * 1e3:g} mm magnet at {f / 1e3:.4g} kHz, "
            f"tall magnet H = {H * 1e3:.4g} mm at {f_tall:.1f} Hz")
    return PaperConvention(variant, D, H, f, f_tall, True, note, solves, time.perf_counter() - t0)


@dataclass(frozen=True, eq=False)
class ConventionSolution:
    """A convention's search result and, when found, the bare magnets it implies, solved for the chain.

    In the chain the bead is not part of the magnet (it sits on it through the contact):
    the convention only fixes the geometry, so ``tall`` and ``short`` are the magnets of
    that (D, H) with a free top (and the variant's support), solved like the study's.
    """

    convention: PaperConvention
    tall: object = None  # MagnetSolution or None
    short: object = None

    def to_record(self) -> tuple[dict, dict]:
        """(arrays, JSON-able dict) for the cache."""
        arrays, meta = {}, {"convention": asdict(self.convention), "parts": []}
        for name in ("tall", "short"):
            sol = getattr(self, name)
            if sol is None:
                continue
            a, m = sol.to_record()
            arrays.update({f"{name}:{k}": v for k, v in a.items()})
            meta[name] = m
            meta["parts"].append(name)
        return arrays, meta

    @classmethod
    def from_record(cls, arrays: dict, meta: dict) -> "ConventionSolution":
        """The solution of :meth:`to_record`'s output (KeyError or TypeError if it is not one)."""
        from ..fem.solution import MagnetSolution

        parts = {}
        for name in meta["parts"]:
            a = {k.split(":", 1)[1]: v for k, v in arrays.items() if k.startswith(name + ":")}
            parts[name] = MagnetSolution.from_record(a, meta[name])
        return cls(PaperConvention(**meta["convention"]), parts.get("tall"), parts.get("short"))


def solve_convention(variant: str, f_cutoff_Hz: float, *, short_mesh_factor: float = SHORT_MESH_FACTOR, min_modes: int = 4,
                     backend: str = "auto", cache: ResultCache | None = None, method: str = "3d",
                     **spec_fields) -> ConventionSolution:
    """:func:`paper_convention`, then the bare magnets of the (D, H_tall) it finds, solved and reduced.

    ``spec_fields`` (element order, material, ...) apply to the search and to the bare
    magnets; the bare ones keep the variant's support but have a free top. The short
    magnet is meshed ``short_mesh_factor`` times coarser than the default, as in the
    study's D sweep. ``method="axisymmetric"``: the bare magnets, and the search of a bare variant (clamped,
    glue), by harmonics on the section (:func:`by_harmonics`); a bead-top variant's search stays 3D.
    """
    from ..fem.geometry import default_mesh_size
    from ..fem.solution import solve_magnet

    conv = paper_convention(variant, cache=cache, method=method, **spec_fields)
    if not conv.found or conv.H_tall is None:
        return ConventionSolution(conv)
    bare = {k: v for k, v in VARIANTS[variant].items() if k not in TOP_FIELDS}
    tall = solve_magnet(MagnetSpec(diameter=conv.D, height=conv.H_tall, **{**bare, **spec_fields}), f_cutoff_Hz,
                        min_modes=min_modes, reduce=True, backend=backend, method=method)
    h = short_mesh_factor * default_mesh_size(conv.D, paper.SHORT_HEIGHT_M, spec_fields.get("resolution") == "fine")
    short = solve_magnet(MagnetSpec(diameter=conv.D, height=paper.SHORT_HEIGHT_M, mesh_size=h,
                                    **{**bare, **spec_fields}), f_cutoff_Hz, min_modes=min_modes, reduce=True,
                         backend=backend, method=method)
    return ConventionSolution(conv, tall, short)
