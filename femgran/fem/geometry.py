"""Magnet geometry and tetrahedral meshes: the cylinder spec (the mesh cache key) and :class:`TetMesh`.

Frame: the magnet's axis is y, its base at y = 0, its top at y = H, the bead's
contact point at (0, H, 0). A glue layer, when present, occupies -t_g <= y <= 0
and is clamped at y = -t_g.

Meshes are held as :class:`TetMesh` (numpy arrays, SI units) with named groups,
in scikit-fem's / VTK's node order (tetra10: vertices, then edges 01, 12, 02,
03, 13, 23). They are built with gmsh, saved and cached by :mod:`femgran.fem.meshing`.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import json
import math
from dataclasses import asdict, dataclass, field

import numpy as np

#: Magnet diameter assumed throughout (the paper does not give it) [m].
DEFAULT_DIAMETER_M = 10e-3
#: Height [m] of the tall preset: first flexural mode of the bare clamped magnet = 3.4 kHz,
#: from ``calibrate_height(3400, 10e-3)`` at default resolution (tests recompute it).
TALL_HEIGHT_M = 42.94e-3
#: What the top face carries: nothing, the bead bonded as a rigid body, the bead as a point mass.
TOPS = ("free", "bead-bonded", "bead-mass")

__all__ = ["CylinderSpec", "TetMesh", "default_mesh_size", "default_bond_grading", "DISC_ASPECT"]

_MESH_FORMAT = 1  # bump when the cached file layout changes


#: Below this H/D a cylinder is meshed as a disc (:func:`default_mesh_size`): its in-plane size
#: follows its thickness (H/4) rather than the tall rule's H/7, which made a 10 x 4 mm magnet 2.5x the
#: tall one's DOFs for a 3x smaller error than needed (benchmarks/bench_mesh_rule.py).
DISC_ASPECT = 0.7


def default_mesh_size(diameter: float, height: float, fine: bool = False) -> float:
    """The package's default element size [m] for a cylinder, chosen from measured errors.

    Tall (H/D >= :data:`DISC_ASPECT`): ``min(D/5, H/7)`` (``min(D/6.5, H/9)`` when ``fine``).
    Discs (H/D below it): ``H/4`` clipped to ``[min(D/20, H/1.5), D/10]`` (``H/6`` in
    ``[min(D/30, H/1.5), 0.7 D/9]`` when ``fine``); both rules meet at H/D = 0.7. With curved P2
    and the default edge grading this puts f_flex1 within 1e-3 of converged for H/D in [0.1, 4.3]
    (measured), the torsional frequency within 2.3e-4 there and within 1e-4 for H/D in [1, 20]
    (docs/validation.md, "Mesh rule across aspect ratios").
    """
    D, H = diameter, height
    if H >= DISC_ASPECT * D:
        return min(D / (6.5 if fine else 5), H / (9 if fine else 7))
    # the floor stays below H/1.5 (at least ~2 layers through a very thin disc)
    if fine:
        return min(max(H / 6, min(D / 30, H / 1.5)), DISC_ASPECT * D / 9)
    return min(max(H / 4, min(D / 20, H / 1.5)), D / 10)


def default_edge_grading(diameter: float, height: float, mesh_size: float,
                         fine: bool = False) -> tuple[float, float]:
    """Default (edge_size, edge_distance) [m] of the grading towards the clamped edge.

    The clamped circle carries a stress singularity that limits P2 to about
    O(h^1.2) in frequency; grading the elements linearly from ``edge_size`` =
    mesh_size/8 (/20 when ``fine``) at the edge to ``mesh_size`` at ``edge_distance``
    restores most of the accuracy. The singular zone scales with the thinner dimension,
    but a thin disc needs it at least D/10 wide (measured: H/D = 0.1, f_flex1 1.7e-3 -> 9e-4).
    """
    D, H = diameter, height
    return mesh_size / (20 if fine else 8), max(min(D, H) / 3, min(H, D / 10))


#: The bond rim's smallest element over the bond radius at the default mesh (:func:`default_bond_grading`).
BOND_EDGE_FACTOR = 1 / 50
#: The bond rim's grading reaches the mesh size at this many default element sizes from the rim.
BOND_EDGE_REACH = 3.0
#: CylinderSpec fields left out of its cache key at these values (added after meshes were cached:
#: every mesh made before them keeps its key).
_KEY_OMITTED_DEFAULTS = {"edge_power": None, "patch_edge_size": None, "patch_edge_distance": None}


def default_bond_grading(diameter: float, height: float, mesh_size: float, bond_radius: float,
                         fine: bool = False) -> tuple[float, float]:
    """Default (size, distance) [m] of the grading towards the rim of a bonded disc (``bond_radius``).

    A rigid disc bonded over part of the top face (the ``bead-bonded`` top with a bond radius)
    has a singular line at its rim (a bonded rigid punch: displacement ~ r^(1/2)), and the
    bead rocking on it strains a zone about the bond's size around it. Ungraded, the default
    mesh put f_flex1 of a 1 mm bond on the 10 x 4 mm magnet 13 % high. The size grows linearly
    from ``size`` at the rim to ``mesh_size`` at ``distance`` = :data:`BOND_EDGE_REACH` default
    element sizes (fixed: the grading's slope, about 1/3 at the default, goes as
    ``mesh_size``). ``size`` is :data:`BOND_EDGE_FACTOR` x the bond radius (/2 when ``fine``)
    at the default element size and goes as ``mesh_size^2``: the rim's error then falls as
    ``mesh_size^2``, the rate the two-level error estimate assumes (its mesh 1.5x coarser is
    2.25x coarser at the rim). Measured: docs/validation.md, "Grading toward the edges".
    """
    h_ref = default_mesh_size(diameter, height, fine)
    size = BOND_EDGE_FACTOR / (2 if fine else 1) * bond_radius * (mesh_size / h_ref) ** 2
    return min(size, mesh_size / 8), BOND_EDGE_REACH * h_ref


@dataclass(frozen=True)
class CylinderSpec:
    """Everything that defines a cylinder mesh (the cache key).

    Attributes
    ----------
    diameter, height : float
        D and H [m].
    mesh_size : float or None
        Target element size [m]; None = :func:`default_mesh_size`.
    order : int
        Geometric order of the mesh, 1 (straight) or 2 (curved, isoparametric P2).
    glue_thickness : float
        Glue layer thickness t_g [m] below the magnet (0 = none).
    refine_radius : float
        Radius [m] of the refined zone around the contact point (0 = none).
    refine_size : float or None
        Element size [m] inside the refined zone (default mesh_size / 4).
    refine_growth : float or None
        Beyond the refined zone the element size grows linearly with the distance at this
        slope (size / distance) back to ``mesh_size``; None = over 1.5 mesh sizes.
    patch_radius : float
        Radius [m] of a circle around (0, H, 0) imprinted on the top face (0 = none): element
        edges follow it, so a load on that disc is integrated exactly (surface group ``patch``).
    edge_size : float or None
        Element size [m] at the clamped edge (the circle y = -t_g, and y = 0 with a
        glue layer), where the stress is singular and limits the convergence rate;
        None = no grading. It grows linearly to ``mesh_size`` over ``edge_distance``.
    edge_distance : float or None
        Length [m] of that grading (default D / 2).
    edge_power : float or None
        None (default): the grading above is linear, size ``edge_size + (mesh_size - edge_size)
        d / edge_distance`` at a distance d from the clamped circle. A number beta in (0, 2]:
        the size is ``mesh_size (d / edge_distance)^beta``, clipped to [edge_size, mesh_size]
        (beta = 1: proportional to d, the geometric grading of hp refinement). Opt-in, for
        measurements (benchmarks/bench_vs_ngsolve.py --grading); no default uses it.
    patch_edge_size : float or None
        Element size [m] at the ``patch`` circle's rim (y = H, r = patch_radius), growing
        linearly to ``mesh_size`` over ``patch_edge_distance``; None = no grading there (the
        ``bead-bonded`` top's bond: :func:`default_bond_grading`).
    patch_edge_distance : float or None
        Length [m] of that grading (default ``mesh_size``).
    """

    diameter: float
    height: float
    mesh_size: float | None = None
    order: int = 2
    glue_thickness: float = 0.0
    refine_radius: float = 0.0
    refine_size: float | None = None
    edge_size: float | None = None
    edge_distance: float | None = None
    refine_growth: float | None = None
    patch_radius: float = 0.0
    edge_power: float | None = None
    patch_edge_size: float | None = None
    patch_edge_distance: float | None = None

    def __post_init__(self) -> None:
        for name in ("diameter", "height"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"magnet {name} must be > 0 m, got {v!r}")
        if self.mesh_size is None:
            object.__setattr__(self, "mesh_size", default_mesh_size(self.diameter, self.height))
        h = self.mesh_size
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"mesh size must be > 0 m, got {h!r}")
        if h > max(self.diameter, self.height):
            raise ValueError(
                f"mesh size {h * 1e3:.4g} mm is larger than the body "
                f"(D = {self.diameter * 1e3:.4g} mm, H = {self.height * 1e3:.4g} mm)"
            )
        if self.order not in (1, 2):
            raise ValueError(f"mesh order must be 1 or 2, got {self.order!r}")
        tg = self.glue_thickness
        if not (math.isfinite(tg) and tg >= 0):
            raise ValueError(f"glue thickness must be >= 0 m, got {tg!r}")
        if tg >= self.height:
            raise ValueError(
                f"glue thickness {tg * 1e6:.4g} um is not thinner than the magnet (H = {self.height * 1e3:.4g} mm)"
            )
        if not (math.isfinite(self.refine_radius) and 0 <= self.refine_radius < self.diameter / 2):
            raise ValueError(f"refine radius must be in [0, D/2), got {self.refine_radius!r}")
        if not (math.isfinite(self.patch_radius) and 0 <= self.patch_radius < 0.999 * self.diameter / 2):
            raise ValueError(f"patch radius must be in [0, D/2) (inside the top face), got {self.patch_radius!r}")
        if self.refine_growth is not None and not (math.isfinite(self.refine_growth) and self.refine_growth > 0):
            raise ValueError(f"refine growth must be > 0, got {self.refine_growth!r}")
        if self.refine_size is not None and not (math.isfinite(self.refine_size) and 0 < self.refine_size <= h):
            raise ValueError(f"refine size must be in (0, mesh_size], got {self.refine_size!r}")
        if self.edge_size is not None and not (math.isfinite(self.edge_size) and 0 < self.edge_size <= h):
            raise ValueError(f"edge size must be in (0, mesh_size], got {self.edge_size!r}")
        if self.edge_distance is not None and not (math.isfinite(self.edge_distance) and self.edge_distance > 0):
            raise ValueError(f"edge grading distance must be > 0, got {self.edge_distance!r}")
        if self.edge_power is not None and not (math.isfinite(self.edge_power) and 0 < self.edge_power <= 2):
            raise ValueError(f"edge grading power must be in (0, 2], got {self.edge_power!r}")
        if self.patch_edge_size is not None:
            if self.patch_radius <= 0:
                raise ValueError("a patch edge size needs a patch (patch_radius > 0)")
            if not (math.isfinite(self.patch_edge_size) and 0 < self.patch_edge_size <= h):
                raise ValueError(f"patch edge size must be in (0, mesh_size], got {self.patch_edge_size!r}")
        if self.patch_edge_distance is not None and not (math.isfinite(self.patch_edge_distance)
                                                         and self.patch_edge_distance > 0):
            raise ValueError(f"patch edge grading distance must be > 0, got {self.patch_edge_distance!r}")

    def key(self) -> str:
        """Hash of every input (and of the mesher's version), naming the cache entry."""
        gmsh_version = _gmsh_version()
        spec = {k: v for k, v in asdict(self).items()
                if not (k in _KEY_OMITTED_DEFAULTS and v == _KEY_OMITTED_DEFAULTS[k])}
        payload = json.dumps({"spec": spec, "gmsh": gmsh_version, "format": _MESH_FORMAT}, sort_keys=True)
        return hashlib.sha256(payload.encode()).hexdigest()[:24]


@functools.lru_cache(maxsize=1)
def _gmsh_version() -> str:
    """gmsh's installed version, looked up once (the package metadata scan cost ~0.5 ms per key: a study plans
    128 of them)."""
    try:
        return importlib.metadata.version("gmsh")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover
        return "unknown"


@dataclass(frozen=True, eq=False)
class TetMesh:
    """A tetrahedral mesh with named groups (SI units).

    Attributes
    ----------
    points : ndarray, shape (npoints, 3)
        Node coordinates [m].
    tets : ndarray of int, shape (nel, 4) or (nel, 10)
        Connectivity in VTK / scikit-fem order.
    facets : dict of str to ndarray, shape (nf, 3) or (nf, 6)
        Boundary (or interface) triangles of each named surface group.
    volumes : dict of str to ndarray of int
        Element indices of each named volume group (together: all elements).
    """

    points: np.ndarray
    tets: np.ndarray
    facets: dict = field(default_factory=dict)
    volumes: dict = field(default_factory=dict)

    @property
    def order(self) -> int:
        """Geometric order: 1 (tetra4) or 2 (tetra10)."""
        return 2 if self.tets.shape[1] == 10 else 1

    @property
    def nvertices(self) -> int:
        """Number of distinct element corner nodes."""
        return np.unique(self.tets[:, :4]).size

    def volume(self) -> float:
        """Volume [m^3] (exact for the mesh's geometry: quadratic map integrated exactly)."""
        from skfem import Basis, ElementTetP0, Functional

        m = to_skfem(self)
        basis = Basis(m, ElementTetP0(), intorder=3 if self.order == 2 else 1)

        @Functional
        def one(w):
            return 1.0 + 0.0 * w.x[0]

        return float(one.assemble(basis))

    def summary(self) -> dict:
        """Node and element counts, for JSON output."""
        return {"nodes": int(self.points.shape[0]), "elements": int(self.tets.shape[0]), "order": self.order}


def to_skfem(mesh: TetMesh, element_order: int | None = None):
    """A scikit-fem mesh for ``mesh``.

    Returns
    -------
    skfem.MeshTet1 or skfem.MeshTet2
        MeshTet2 (curved) when ``mesh`` is second order and P2 is asked for;
        vertices are numbered in the order of their mesh node numbers.
    """
    from skfem import MeshTet1, MeshTet2

    order = element_order or mesh.order
    if mesh.order == 2 and order == 2:
        skm = MeshTet2(np.ascontiguousarray(mesh.points.T), np.ascontiguousarray(mesh.tets.T))
    else:
        verts = mesh.tets[:, :4]
        uniq, inv = np.unique(verts, return_inverse=True)
        skm = MeshTet1(np.ascontiguousarray(mesh.points[uniq].T),
                       np.ascontiguousarray(inv.reshape(verts.shape).T, dtype=np.int32))
    return skm
