"""What a mesh's body looks like to the mode classifier: its axes of revolution, if any."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .elasticity import ElasticModel

__all__ = ["BodyShape", "body_shape"]


@dataclass(frozen=True)
class BodyShape:
    """What :func:`body_shape` sees in a mesh: how ``classify="auto"`` labels its modes.

    Attributes
    ----------
    kind : {"beam", "plate", "sphere", "solid"}
        ``beam``: axisymmetric about exactly one coordinate axis (a cylinder, a ring, a
        disc: beam labels along it); ``sphere``: axisymmetric about all three; ``plate``: not
        axisymmetric, its smallest bounding-box extent at most half the middle one; ``solid``:
        anything else.
    axis : str or None
        ``"x"``, ``"y"`` or ``"z"``: the symmetry axis (beam) or the plate's normal.
    centre : ndarray, shape (3,)
        Bounding-box centre [m] (the axis passes through it; the sphere's centre).
    """

    kind: str
    axis: str | None
    centre: np.ndarray


def _boundary_nodes(mesh) -> np.ndarray:
    """Corner nodes on the body's boundary (faces of one tetrahedron only)."""
    t = mesh.tets[:, :4]
    faces = np.concatenate([t[:, [0, 1, 2]], t[:, [0, 1, 3]], t[:, [0, 2, 3]], t[:, [1, 2, 3]]])
    faces = np.sort(faces, axis=1)
    uniq, counts = np.unique(faces, axis=0, return_counts=True)
    return np.unique(uniq[counts == 1])


def _axisymmetric_about(p: np.ndarray, centre: np.ndarray, a: int, tol: float = 0.08) -> bool:
    """Whether boundary points ``p`` look the same in every direction around axis ``a`` through ``centre``.

    The angular harmonics m = 1..4 of the boundary nodes, weighted by r^2 (the distance from the
    axis squared), are compared with their sum: |sum r^2 e^{i m theta}| / sum r^2 is ~1/sqrt(N)
    (<= 0.03 measured on spheres and cylinders) for a surface of revolution, 0.3 (m = 4) for a
    square plate about its normal, 0.5 (m = 2) for a cylinder about a transverse axis.
    """
    b, c = [i for i in range(3) if i != a]
    u, v = p[:, b] - centre[b], p[:, c] - centre[c]
    r2 = u * u + v * v
    total = r2.sum()
    if total <= 0:
        return False
    th = np.arctan2(v, u)
    return all(abs((r2 * np.exp(1j * m * th)).sum()) / total < tol for m in (1, 2, 3, 4))


def body_shape(model: ElasticModel) -> BodyShape:
    """Beam (axisymmetric about one coordinate axis), sphere, plate or solid: see :class:`BodyShape`.

    Only the coordinate axes are tried (a tilted cylinder is a ``solid``), through the
    bounding-box centre.
    """
    mesh = model.mesh
    p = mesh.points[_boundary_nodes(mesh)]
    lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
    centre = 0.5 * (lo + hi)
    centre = np.where(np.abs(centre) <= 1e-9 * np.ptp(mesh.points, axis=0).max(), 0.0, centre)
    sym = [a for a in range(3) if _axisymmetric_about(p, centre, a)]
    if len(sym) == 1:
        return BodyShape("beam", "xyz"[sym[0]], centre)
    if len(sym) == 3:
        return BodyShape("sphere", None, centre)
    ext = hi - lo
    order = np.argsort(ext)
    if ext[order[0]] <= 0.5 * ext[order[1]]:
        return BodyShape("plate", "xyz"[order[0]], centre)
    return BodyShape("solid", None, centre)
