"""Inputs and results of the magnetostatic model: constants, B-H curves, result dataclasses, the set-up."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ... import paper

MU0 = 1.25663706212e-6  #: vacuum permeability [H/m] (CODATA 2018)
BR_T = 1.37  #: remanence of the paper's NdFeB magnets [T]
#: What the meshes are graded for: height / diameter and bead diameter / diameter each in this range,
#: a gap > 0 in ``GAP_RANGE_REL`` x the largest body size (the magnet's radius and height, the bead's radius).
RATIO_RANGE = (1e-2, 1e2)
GAP_RANGE_REL = (1e-6, 1e2)
RECOIL_MU = 1.05  #: recoil relative permeability of sintered NdFeB
_BEAD_D = paper.BEAD_DIAMETER_M


@dataclass(frozen=True)
class FrohlichCurve:
    """Fröhlich–Kennelly B(H) = μ0 H + J_s H/(H + H_a), initial relative permeability μ_i.

    All functions take |B| [T] and return SI values; H(B) is the positive root of
    μ0 H² + (μ0 H_a + J_s - B) H - B H_a = 0 in its cancellation-free form.
    """

    Js_T: float
    mu_i: float

    @property
    def Ha(self) -> float:
        """H_a [A/m]: the field of the curve's knee, from J_s and the initial permeability mu_i."""
        return self.Js_T / (MU0 * (self.mu_i - 1.0))

    def nu(self, b):
        """ν = H/B [m/H], and dH/dB [m/H]."""
        Ha, p = self.Ha, MU0 * self.Ha + self.Js_T - b
        disc = np.sqrt(p * p + 4 * MU0 * b * Ha)
        pos = p > 0
        nu = np.where(pos, 2 * Ha / np.where(pos, p + disc, 1.0), (disc - p) / (2 * MU0 * np.maximum(b, 1e-300)))
        H = nu * b
        return nu, 1.0 / (MU0 + self.Js_T * Ha / (H + Ha) ** 2)

    def energy(self, b):
        """Energy density W(B) = ∫_0^B H dB = B H - ∫_0^H B dH [J/m³]."""
        H = self.nu(b)[0] * b
        return b * H - (0.5 * MU0 * H * H + self.Js_T * (H - self.Ha * np.log1p(H / self.Ha)))


#: Named B-H curves. "steel-440C": the middle of the range a published table gives for martensitic
#: stainless steels (saturation flux density 1.3-1.4 T, relative permeability 750-950; NeoMag Co.,
#: "Magnetism of Stainless Steel", neomag.jp glossary; its martensitic examples include SUS440F, the
#: free-machining 440C). No measured curve of 440C itself was found; docs/validation.md shows F's
#: sensitivity to both parameters (hardened steel may be magnetically harder than the table's).
BH_CURVES = {"steel-440C": FrohlichCurve(Js_T=1.35, mu_i=850.0)}


@dataclass(frozen=True)
class ForceResult:
    """The pull on the bead.

    Attributes
    ----------
    F_N : float
        Attractive force magnet -> bead [N] (> 0 pulls the bead onto the face).
    F_error_estimate_rel : float
        Estimated relative error of F_N: two-level mesh Richardson, plus (gap 0) the
        extrapolation's uncertainty.
    gap_um : float
        The gap [µm] F_N is for (0 = touching, extrapolated).
    B_face_center_T : float
        B_z on the axis at the top face's centre [T], bead present (gap 0: extrapolated like F).
    method : str
    ndof : int
        Unknowns of the finest solve.
    timings_s : dict
    F_virtual_work_N : float or None
        The virtual-work cross-check at the (smallest solved) gap, when asked.
    gaps_solved_um, F_at_gaps_N : tuple
        The gaps solved and F there (finest mesh).
    field : FieldResult or None
        The finest solve's field (smallest gap), when asked.
    """

    F_N: float
    F_error_estimate_rel: float
    gap_um: float
    B_face_center_T: float
    method: str
    ndof: int
    timings_s: dict
    F_virtual_work_N: float | None = None
    gaps_solved_um: tuple = ()
    F_at_gaps_N: tuple = ()
    field: FieldResult | None = None


@dataclass(frozen=True)
class FieldResult:
    """B at points: ``points_m`` (n, 2) as (r, z) [m], ``B_T`` (n, 2) as (B_r, B_z) [T].

    For a whole field, ``triangles`` (m, 3) index ``points_m``, ``B_cells_T`` (m, 2) is B at their
    centroids (B_T at a vertex is one side's: B_t jumps across the magnet's side) and ``psi_Wb`` (n,)
    the flux function r A_φ [Wb/rad], whose contours are the field lines.
    """

    points_m: np.ndarray
    B_T: np.ndarray
    ndof: int
    triangles: np.ndarray | None = None
    B_cells_T: np.ndarray | None = None
    psi_Wb: np.ndarray | None = None


@dataclass(frozen=True)
class _Setup:
    """One configuration: magnet (R > 0) and/or sphere (a > 0), SI; ``level`` scales every mesh size."""

    R: float = 0.0
    H: float = 0.0
    Br: float = BR_T
    mu_rec: float = RECOIL_MU
    a: float = 0.0
    g: float = 0.0
    sphere: object = 100.0  # μ_r (float) or a FrohlichCurve
    B0: float = 0.0  # uniform applied B_z [T] (reduced-field problems)
    level: float = 1.0
    R0: float = 0.0  # Kelvin radius (0: from the extent)
    reach: float = 0.0  # points to probe lie within this distance of the origin
    probes: tuple = ()  # (r, z) points where B is wanted: the mesh is refined around them

    @property
    def zs(self) -> float:
        return self.H + self.g + self.a

    def kelvin(self) -> tuple[float, float, float]:
        """(z_c, R0, z_K): centre and radius of the air disc, centre of its Kelvin image."""
        top = self.zs + self.a if self.a > 0 else self.H
        zc, extent = 0.5 * top, max(math.hypot(max(self.R, self.a), 0.5 * top), self.reach + 0.5 * top)
        if self.R0 and self.R0 < 1.1 * extent:
            raise ValueError(f"air_radius must enclose magnet and bead: >= {1.1 * extent!r} m, got {self.R0!r} m")
        R0 = self.R0 or 1.25 * extent
        return zc, R0, zc + 3 * R0
