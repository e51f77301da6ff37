"""Magnet geometry and tetrahedral meshes (gmsh, OpenCASCADE kernel), with a mesh cache.

Frame: the magnet's axis is y, its base at y = 0, its top at y = H, the bead's
contact point at (0, H, 0). A glue layer, when present, occupies -t_g <= y <= 0
and is clamped at y = -t_g.

Meshes are held as :class:`TetMesh` (numpy arrays, SI units) with named groups,
in scikit-fem's / VTK's node order (tetra10: vertices, then edges 01, 12, 02,
03, 13, 23). gmsh is imported only inside :func:`build_cylinder_mesh`; meshio
only to save and load.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import threading
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .._cache import cache_dir
from ..errors import ComputationError

__all__ = [
    "CylinderSpec",
    "TetMesh",
    "build_cylinder_mesh",
    "mesh_cylinder",
    "save_mesh",
    "load_mesh",
    "cache_dir",
    "default_mesh_size",
]

_GMSH_LOCK = threading.Lock()  # gmsh keeps global state: one model at a time per process
_GMSH_TO_VTK = {11: [0, 1, 2, 3, 4, 5, 6, 7, 9, 8], 4: [0, 1, 2, 3], 9: [0, 1, 2, 3, 4, 5], 2: [0, 1, 2]}
_MESH_FORMAT = 1  # bump when the cached file layout changes


def default_mesh_size(diameter: float, height: float, fine: bool = False) -> float:
    """The package's default element size [m] for a cylinder, chosen from ``femgran convergence``.

    ``min(D/5, H/7)`` (``min(D/6.5, H/9)`` when ``fine``), but for flat discs
    not below ``min(H/1.5, D/20)`` (``D/30`` when ``fine``): with curved P2
    this puts the exact torsional frequency within 1e-4 for H/D in [0.5, 20]
    and 1e-3 for H/D = 0.1 (see docs/validation.md).
    """
    D, H = diameter, height
    h = min(D / (6.5 if fine else 5), H / (9 if fine else 7))
    return min(D / 5, max(h, min(H / 1.5, D / (30 if fine else 20))))


def default_edge_grading(diameter: float, height: float, mesh_size: float,
                         fine: bool = False) -> tuple[float, float]:
    """Default (edge_size, edge_distance) [m] of the grading towards the clamped edge.

    The clamped circle carries a stress singularity that limits P2 to about
    O(h^1.2) in frequency; grading the elements linearly from ``edge_size`` at
    the edge to ``mesh_size`` at ``edge_distance`` restores most of the accuracy.
    """
    D, H = diameter, height
    ratio = (20 if fine else 8) if H >= D else 3
    return mesh_size / ratio, min(D, H) / 3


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

    def key(self) -> str:
        """Hash of every input (and of the mesher's version), naming the cache entry."""
        import importlib.metadata as md

        try:
            gmsh_version = md.version("gmsh")
        except md.PackageNotFoundError:  # pragma: no cover
            gmsh_version = "unknown"
        payload = json.dumps({"spec": asdict(self), "gmsh": gmsh_version, "format": _MESH_FORMAT},
                             sort_keys=True)
        return hashlib.sha256(payload.encode()).hexdigest()[:24]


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


# ----------------------------------------------------------------------------- gmsh


@contextlib.contextmanager
def _gmsh_session(verbose: bool = False):
    """An initialised gmsh that prints nothing unless asked, finalised whatever happens.

    ``interruptible=False`` keeps gmsh from installing a SIGINT handler, which
    fails outside the main thread. gmsh still installs C-level handlers for other
    signals (SIGTERM kills the process outright); Python's own handlers are put back
    so a terminated run unwinds and removes its staged output.
    """
    import signal
    import threading

    import gmsh

    main = threading.current_thread() is threading.main_thread()
    saved = {s: signal.getsignal(s) for s in (signal.SIGTERM,)} if main else {}
    with _GMSH_LOCK:
        gmsh.initialize(readConfigFiles=False, interruptible=False)
        for sig, handler in saved.items():
            if handler is not None:
                signal.signal(sig, handler)
        try:
            gmsh.option.setNumber("General.Terminal", 1 if verbose else 0)
            gmsh.option.setNumber("General.Verbosity", 5 if verbose else 0)
            yield gmsh
        finally:
            gmsh.finalize()


def build_cylinder_mesh(spec: CylinderSpec, *, verbose: bool = False) -> TetMesh:
    """Mesh a cylinder (and its glue layer) with gmsh's OpenCASCADE kernel.

    Physical groups: volumes ``magnet`` (and ``glue``); surfaces ``base`` (the
    clamped face: bottom of the glue if any), ``top``, ``side`` (the magnet's),
    and ``interface`` (magnet–glue) with a glue layer; ``patch`` (the disc of
    ``patch_radius``, part of ``top``) when asked. The contact point (0, H, 0) is a
    mesh node; a refined zone around it when ``refine_radius > 0``.
    """
    R, H, h, tg = spec.diameter / 2, spec.height, spec.mesh_size, spec.glue_thickness
    with _gmsh_session(verbose) as gmsh:
        occ = gmsh.model.occ
        gmsh.model.add("magnet")
        mag = occ.addCylinder(0, 0, 0, 0, H, 0, R)
        vols = [(3, mag)]
        if tg > 0:
            glue = occ.addCylinder(0, -tg, 0, 0, tg, 0, R)
            out, _ = occ.fragment([(3, mag)], [(3, glue)])
            vols = out
        if spec.patch_radius > 0:
            # a disc on the top face, fragmented with the solid: the face splits along the circle
            disk = occ.addDisk(0, H, 0, spec.patch_radius, spec.patch_radius, zAxis=[0, 1, 0], xAxis=[1, 0, 0])
            out, _ = occ.fragment(vols, [(2, disk)])
            vols = [e for e in out if e[0] == 3]
        occ.synchronize()
        centre = gmsh.model.occ.addPoint(0, H, 0, h)
        occ.synchronize()

        def com(dim, tag):
            return np.array(occ.getCenterOfMass(dim, tag))

        vol_mag = [t for d, t in vols if com(3, t)[1] > 0]
        vol_glue = [t for d, t in vols if com(3, t)[1] < 0]
        tol = 1e-9 * max(H, R)
        top, base, side, interface = [], [], [], []
        for _, s in gmsh.model.getEntities(2):
            c = com(2, s)
            if abs(c[1] - H) < tol:
                top.append(s)
            elif abs(c[1] + tg) < tol:
                base.append(s)
            elif tg > 0 and abs(c[1]) < tol:
                interface.append(s)
            elif c[1] > 0:
                side.append(s)
        patch = []
        if spec.patch_radius > 0:
            area = math.pi * spec.patch_radius**2
            patch = [s for s in top if abs(occ.getMass(2, s) / area - 1) < 1e-6]
            if len(patch) != 1:
                raise ComputationError("gmsh did not split the top face along the patch circle")
        gmsh.model.mesh.embed(0, [centre], 2, (patch or top)[0])
        gmsh.model.addPhysicalGroup(3, vol_mag, name="magnet")
        if vol_glue:
            gmsh.model.addPhysicalGroup(3, vol_glue, name="glue")
        for name, tags in (("base", base), ("top", top), ("side", side), ("interface", interface),
                           ("patch", patch)):
            if tags:
                gmsh.model.addPhysicalGroup(2, tags, name=name)

        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.option.setNumber("Mesh.MeshSizeMin", min(h, spec.refine_size or h, spec.edge_size or h) / 4)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 12)  # >= 12 edges around a circle
        gmsh.option.setNumber("Mesh.Algorithm3D", 1)  # Delaunay: deterministic, robust
        gmsh.option.setNumber("General.NumThreads", 1)
        fields = []
        field = gmsh.model.mesh.field

        def threshold(kind, tags, size_min, dist_min, dist_max):
            if kind == "MathEval":
                f_dist = field.add("MathEval")
                field.setString(f_dist, "F", tags)
            else:
                f_dist = field.add("Distance")
                field.setNumbers(f_dist, kind, tags)
            f_thr = field.add("Threshold")
            field.setNumber(f_thr, "InField", f_dist)
            field.setNumber(f_thr, "SizeMin", size_min)
            field.setNumber(f_thr, "SizeMax", h)
            field.setNumber(f_thr, "DistMin", dist_min)
            field.setNumber(f_thr, "DistMax", dist_max)
            fields.append(f_thr)

        if spec.refine_radius > 0:
            size = spec.refine_size or h / 4
            reach = 1.5 * h if spec.refine_growth is None else (h - size) / spec.refine_growth
            threshold("PointsList", [centre], size, spec.refine_radius, spec.refine_radius + reach)
        if spec.edge_size is not None:
            # analytic distance to the clamped circle(s): much cheaper than a sampled Distance field
            circles = [-tg] + ([0.0] if tg > 0 else [])
            dist = [f"Sqrt((Sqrt(x*x + z*z) - {R!r})^2 + (y - ({y0!r}))^2)" for y0 in circles]
            expr = dist[0] if len(dist) == 1 else f"Min({dist[0]}, {dist[1]})"
            threshold("MathEval", expr, spec.edge_size, 0.0, spec.edge_distance or R)
        if fields:
            f_min = field.add("Min")
            field.setNumbers(f_min, "FieldsList", fields)
            field.setAsBackgroundMesh(f_min)
            gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
        gmsh.model.mesh.generate(3)
        if spec.order == 2:
            gmsh.option.setNumber("Mesh.SecondOrderLinear", 0)  # mid-edge nodes on the true surface
            gmsh.model.mesh.setOrder(2)
        return _extract(gmsh)


def _extract(gmsh) -> TetMesh:
    """Nodes, tetrahedra and named groups of the current gmsh model, in VTK order."""
    tags, coords, _ = gmsh.model.mesh.getNodes()
    points = coords.reshape(-1, 3)
    index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(tags.size)

    def elements(dim, entity):
        types, _, nodes = gmsh.model.mesh.getElements(dim, entity)
        out = []
        for t, n in zip(types, nodes):
            if t not in _GMSH_TO_VTK:
                continue
            perm = _GMSH_TO_VTK[t]
            conn = index[np.asarray(n, dtype=np.int64)].reshape(-1, len(perm))
            out.append(conn[:, perm])
        return np.vstack(out) if out else np.zeros((0, 3), dtype=np.int64)

    tets, volumes, facets = [], {}, {}
    start = 0
    for dim, ptag in gmsh.model.getPhysicalGroups(3):
        name = gmsh.model.getPhysicalName(dim, ptag)
        blocks = [elements(3, e) for e in gmsh.model.getEntitiesForPhysicalGroup(dim, ptag)]
        t = np.vstack(blocks)
        tets.append(t)
        volumes[name] = np.arange(start, start + t.shape[0])
        start += t.shape[0]
    for dim, ptag in gmsh.model.getPhysicalGroups(2):
        name = gmsh.model.getPhysicalName(dim, ptag)
        facets[name] = np.vstack([elements(2, e) for e in gmsh.model.getEntitiesForPhysicalGroup(dim, ptag)])
    tets = np.vstack(tets)
    # drop nodes that belong to no element (the geometry's construction points)
    used = np.unique(np.concatenate([tets.ravel()] + [f.ravel() for f in facets.values()]))
    renum = np.full(points.shape[0], -1, dtype=np.int64)
    renum[used] = np.arange(used.size)
    return TetMesh(
        points=points[used].copy(),
        tets=renum[tets],
        facets={k: renum[v] for k, v in facets.items()},
        volumes=volumes,
    )


# ----------------------------------------------------------------------------- files and cache


def save_mesh(mesh: TetMesh, path: str | os.PathLike) -> Path:
    """Write a mesh with meshio (VTU, or any format meshio knows by the suffix), atomically.

    Groups are stored as integer cell data ``group`` with a JSON name table in
    ``path + '.groups.json'``.
    """
    import meshio

    from .._io import atomic_write_text

    path = Path(path)
    vol_type = "tetra10" if mesh.order == 2 else "tetra"
    fac_type = "triangle6" if mesh.order == 2 else "triangle"
    names = list(mesh.volumes) + list(mesh.facets)
    vol_tag = np.zeros(mesh.tets.shape[0], dtype=np.int32)
    for name, idx in mesh.volumes.items():
        vol_tag[idx] = names.index(name) + 1
    cells = [(vol_type, mesh.tets)]
    tags = [vol_tag]
    for name, f in mesh.facets.items():
        cells.append((fac_type, f))
        tags.append(np.full(f.shape[0], names.index(name) + 1, dtype=np.int32))
    m = meshio.Mesh(mesh.points, cells, cell_data={"group": tags})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}{path.suffix}")
    try:
        meshio.write(tmp, m)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    groups = {"volumes": list(mesh.volumes), "facets": list(mesh.facets), "names": names}
    atomic_write_text(str(path) + ".groups.json", json.dumps(groups))
    return path


def load_mesh(path: str | os.PathLike) -> TetMesh:
    """Read a mesh written by :func:`save_mesh`.

    Raises
    ------
    ValueError
        If the file cannot be read or is not a mesh of this layout.
    """
    import meshio

    path = Path(path)
    try:
        groups = json.loads(Path(str(path) + ".groups.json").read_text())
        m = meshio.read(path)
    except Exception as exc:
        raise ValueError(f"cannot read mesh {path}: {exc}") from exc
    names = groups["names"]
    tets, vol_tag, facets = None, None, {}
    for block, tag in zip(m.cells, m.cell_data["group"]):
        if block.type in ("tetra", "tetra10"):
            tets, vol_tag = block.data.astype(np.int64), np.asarray(tag)
        else:
            for t in np.unique(tag):
                facets[names[int(t) - 1]] = block.data[tag == t].astype(np.int64)
    if tets is None:
        raise ValueError(f"mesh {path} has no tetrahedra")
    volumes = {n: np.flatnonzero(vol_tag == names.index(n) + 1) for n in groups["volumes"]}
    return TetMesh(points=np.asarray(m.points, dtype=float), tets=tets, facets=facets, volumes=volumes)


def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def mesh_cylinder(spec: CylinderSpec, *, cache: bool = True, verbose: bool = False) -> TetMesh:
    """The mesh of ``spec``, from the user cache when an identical one was built before.

    A cache entry is ``<cache_dir>/meshes/<spec.key()>.vtu`` with a sidecar
    holding the spec and the file's SHA-256; an entry whose file does not match
    its digest, or cannot be read, is rebuilt.
    """
    if not cache:
        return build_cylinder_mesh(spec, verbose=verbose)
    folder = cache_dir() / "meshes"
    path = folder / f"{spec.key()}.vtu"
    meta_path = folder / f"{spec.key()}.json"
    if path.exists() and meta_path.exists():
        try:
            meta = json.loads(meta_path.read_text())
            if meta.get("sha256") == _file_digest(path):
                mesh = load_mesh(path)
                if mesh.points.shape[0] == meta.get("nodes"):
                    return mesh
        except (ValueError, OSError, json.JSONDecodeError):
            pass  # corrupted: rebuild below
    mesh = build_cylinder_mesh(spec, verbose=verbose)
    try:
        from .._io import atomic_write_text

        save_mesh(mesh, path)
        meta = {"spec": asdict(spec), "sha256": _file_digest(path), "nodes": int(mesh.points.shape[0])}
        atomic_write_text(meta_path, json.dumps(meta))
    except OSError:  # a read-only cache must not stop the computation
        pass
    return mesh
