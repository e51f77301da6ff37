"""A body attached to the magnet's top face: the bead as a rigid body, or as a point mass.

Two ties, both acting on an assembled :class:`~femgran.fem.elasticity.ElasticModel`
and returning a new one whose unknowns ``q`` are no longer only the free DOFs:

``rigid`` (:func:`tie_rigid_body`, the ``bead-bonded`` top)
    The nodes of a face group (the whole ``top`` face, or the imprinted ``patch``
    disc of radius ``bond_radius``) are slaved to the six rigid-body DOFs of the
    bead: u = u_r + theta x (x - x_r), with the reference point x_r the face centre
    (the contact point (0, H, 0)). The unknowns are q = (u_kept, u_r, theta) with
    u = T q, and

        K' = T^T K T,    M' = T^T M T + M_b,

    M_b the bead's 6 x 6 mass matrix about x_r: mass m at its centre x_c = x_r + d
    (d = R e_y, the bead resting on the face), rotary inertia I_c about x_c,

        M_b = [[m 1, -m S], [m S, I_c - m S^2]],  S = [d]_x  (S w = d x w),

    which is the kinetic energy m |v_r + w x d|^2 / 2 + w.I_c w / 2 exactly (no
    lumping of the offset). The tie is exact: a rigid motion of the whole body is
    in the range of T, so a free magnet with a tied bead keeps six zero modes, and
    the mass of a rigid translation is the magnet's plus the bead's.
    A bonded patch is rigid: with the whole face bonded this also stiffens the
    top of the magnet (the face cannot warp), which a real bead does only over
    its bond.

``point-mass`` (:func:`add_point_mass`, the ``bead-mass`` top)
    The bead's mass m, without rotary inertia, on the area-average translation of
    a face group (RBE3-like distributing coupling, the ``face`` coupling of
    :mod:`femgran.fem.compliance`): M' = M + m A^T A with A the 3 x ndof averaging
    operator. The unknowns stay the free DOFs and K is untouched, so the point mass
    adds inertia and no stiffness (a rigid tie of a small patch would add both).

The magnet's own mass matrix ``model.M`` is left as it is (mode classification
weights its nodes with it); the attachment adds its part in ``model.reduced()``
and its kinetic energy to the classification (see :meth:`Attachment.family_grams`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from ..materials import Material

__all__ = ["RigidBody", "Attachment", "sphere", "rigid_body_mass_matrix", "tie_rigid_body", "add_point_mass"]


@dataclass(frozen=True)
class RigidBody:
    """A rigid body (SI): mass [kg], inertia tensor about its centre of mass [kg m^2], centre [m]."""

    mass: float
    inertia: np.ndarray
    centre: np.ndarray

    def inertia_about(self, point) -> np.ndarray:
        """Inertia tensor about ``point`` (parallel-axis theorem)."""
        d = np.asarray(self.centre, float) - np.asarray(point, float)
        return np.asarray(self.inertia, float) + self.mass * (d @ d * np.eye(3) - np.outer(d, d))


def sphere(diameter: float, material: Material, centre) -> RigidBody:
    """A homogeneous sphere: m = rho (4/3) pi R^3, I = (2/5) m R^2 about its centre."""
    if not (math.isfinite(diameter) and diameter > 0):
        raise ValueError(f"sphere diameter must be > 0 m, got {diameter!r}")
    R = diameter / 2
    m = material.rho * 4.0 / 3.0 * math.pi * R**3
    return RigidBody(mass=m, inertia=0.4 * m * R**2 * np.eye(3), centre=np.asarray(centre, dtype=float))


def _cross_matrix(d: np.ndarray) -> np.ndarray:
    """[d]_x: the matrix with [d]_x w = d x w."""
    return np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]])


def rigid_body_mass_matrix(body: RigidBody, reference) -> np.ndarray:
    """The 6 x 6 mass matrix of ``body`` in the DOFs (u_ref, theta) of a reference point.

    Velocity of the centre v_c = v_r + w x d (d = centre - reference), so
    T = m |v_c|^2 / 2 + w.I_c w / 2 gives [[m 1, -m S], [m S, I_c - m S^2]], S = [d]_x.
    """
    d = np.asarray(body.centre, float) - np.asarray(reference, float)
    S = _cross_matrix(d)
    m = body.mass
    out = np.zeros((6, 6))
    out[:3, :3] = m * np.eye(3)
    out[:3, 3:] = -m * S
    out[3:, :3] = m * S
    out[3:, 3:] = np.asarray(body.inertia, float) - m * S @ S
    return out


@dataclass(frozen=True, eq=False)
class Attachment:
    """What a tie adds to an :class:`~femgran.fem.elasticity.ElasticModel`.

    Attributes
    ----------
    kind : {"rigid", "point-mass"}
    body : RigidBody
        The attached body (for a point mass: zero inertia, centre at the face centre).
    group : str
        The face group it is tied to.
    T : scipy.sparse.csr_matrix or None
        Full DOFs from the unknowns, u = T q (None: the unknowns are the free DOFs).
    P : scipy.sparse.csr_matrix or None
        A left inverse of T (P T = I): the unknowns of a displacement in T's range.
    M_add : scipy.sparse.csr_matrix
        The body's mass on the unknowns.
    reference : ndarray
        Reference point of the rigid DOFs (the face centre).
    body_dofs : ndarray of int
        Indices in q of (u_r, theta) for ``rigid``.
    A : scipy.sparse.csr_matrix or None
        For ``point-mass``: the 3 x nq face-average translation operator on the unknowns.
    """

    kind: str
    body: RigidBody
    group: str
    T: sp.csr_matrix | None
    P: sp.csr_matrix | None
    M_add: sp.csr_matrix
    reference: np.ndarray
    body_dofs: np.ndarray
    A: sp.csr_matrix | None = None

    def body_motion(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Translation of the body's centre (3, m) and its rotation (3, m) from unknowns q (nq, m)."""
        q = q.reshape(q.shape[0], -1)
        if self.kind == "point-mass":
            return self.A @ q, np.zeros((3, q.shape[1]))
        ur, th = q[self.body_dofs[:3]], q[self.body_dofs[3:]]
        d = np.asarray(self.body.centre) - self.reference
        return ur + np.cross(th.T, d).T, th

    def family_grams(self, q: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
        """The body's kinetic-energy Gram matrices per beam family, and its total energies.

        Families as :func:`femgran.fem.modes.classify_modes`: bending x (u_x with the
        rotation about z), bending z (u_z, rotation about x), torsion (about y), axial (u_y);
        a rigid body's six velocities split exactly among them (inertia about the centre).
        """
        u, th = self.body_motion(q)
        m, J = self.body.mass, np.asarray(self.body.inertia)
        grams = [m * np.outer(u[0], u[0]) + J[2, 2] * np.outer(th[2], th[2]),
                 m * np.outer(u[2], u[2]) + J[0, 0] * np.outer(th[0], th[0]),
                 J[1, 1] * np.outer(th[1], th[1]),
                 m * np.outer(u[1], u[1])]
        total = m * np.einsum("im,im->m", u, u) + np.einsum("im,ij,jm->m", th, J, th)
        return grams, total


def tie_rigid_body(model, group: str, body: RigidBody, reference=None):
    """The model with the nodes of face ``group`` slaved to the six DOFs of a rigid ``body``.

    ``reference`` (default: the centroid of the group's nodes) is the point whose
    translation and the body's rotation are the new unknowns (appended last).

    Raises
    ------
    ValueError
        If the model already has an attachment, or the group shares DOFs with the clamp.
    """
    if model.attachment is not None:
        raise ValueError("the model already has an attachment")
    slaved = model.facet_dofs(group)
    if np.intersect1d(slaved, model.fixed).size:
        raise ValueError(f"face group {group!r} touches the clamped DOFs: it cannot also be tied to a body")
    n = model.K.shape[0]
    nodes = slaved[0::3] // 3
    xyz = model.node_coordinates[nodes]
    ref = xyz.mean(axis=0) if reference is None else np.asarray(reference, dtype=float)
    kept = np.setdiff1d(model.free, slaved)
    nk = kept.size
    nq = nk + 6
    body_dofs = np.arange(nk, nq)
    # rows of the slaved DOFs: u = u_r + theta x r, r = x - x_ref
    r = xyz - ref
    ns = nodes.size
    rows, cols, vals = [np.arange(nk) * 0 + kept], [np.arange(nk)], [np.ones(nk)]
    B = np.zeros((ns, 3, 6))  # rigid map per slaved node
    B[:, [0, 1, 2], [0, 1, 2]] = 1.0
    # theta x r = (th_y r_z - th_z r_y, th_z r_x - th_x r_z, th_x r_y - th_y r_x)
    B[:, 0, 4], B[:, 0, 5] = r[:, 2], -r[:, 1]
    B[:, 1, 5], B[:, 1, 3] = r[:, 0], -r[:, 2]
    B[:, 2, 3], B[:, 2, 4] = r[:, 1], -r[:, 0]
    dof = 3 * nodes[:, None] + np.arange(3)[None, :]  # (ns, 3)
    rows.append(np.repeat(dof.ravel(), 6))
    cols.append(np.tile(body_dofs, 3 * ns))
    vals.append(B.reshape(-1))
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, nq))
    T.eliminate_zeros()
    # left inverse: identity on the kept DOFs, the rigid least-squares fit on the slaved ones
    Bf = B.reshape(3 * ns, 6)
    fit = np.linalg.solve(Bf.T @ Bf, Bf.T)  # (6, 3 ns)
    prow = [np.arange(nk), np.repeat(body_dofs, 3 * ns)]
    pcol = [kept, np.tile(dof.ravel(), 6)]
    pval = [np.ones(nk), fit.ravel()]
    P = sp.csr_matrix((np.concatenate(pval), (np.concatenate(prow), np.concatenate(pcol))), shape=(nq, n))
    Mb = rigid_body_mass_matrix(body, ref)
    ii, jj = np.meshgrid(body_dofs, body_dofs, indexing="ij")
    M_add = sp.csr_matrix((Mb.ravel(), (ii.ravel(), jj.ravel())), shape=(nq, nq))
    att = Attachment(kind="rigid", body=body, group=group, T=T, P=P, M_add=M_add, reference=ref,
                     body_dofs=body_dofs)
    return replace(model, attachment=att)


def add_point_mass(model, group: str, mass: float):
    """The model with a point ``mass`` [kg] on the area-average translation of face ``group``.

    M' = M + m A^T A on the free DOFs, A the face coupling's translation rows
    (:func:`femgran.fem.compliance.face_coupling`); K and the unknowns are unchanged.
    """
    from .compliance import face_coupling

    if model.attachment is not None:
        raise ValueError("the model already has an attachment")
    if not (math.isfinite(mass) and mass >= 0):
        raise ValueError(f"point mass must be >= 0 kg, got {mass!r}")
    G = face_coupling(model, group)
    A = G[:3][:, model.free].tocsr()
    M_add = (mass * (A.T @ A)).tocsr()
    nodes = model.facet_dofs(group)[0::3] // 3
    centre = model.node_coordinates[nodes].mean(axis=0)
    centre[[0, 2]] = 0.0
    body = RigidBody(mass=float(mass), inertia=np.zeros((3, 3)), centre=centre)
    att = Attachment(kind="point-mass", body=body, group=group, T=None, P=None, M_add=M_add, reference=centre,
                     body_dofs=np.zeros(0, dtype=int), A=A)
    return replace(model, attachment=att)
