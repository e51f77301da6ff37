"""Mode classification from the mode shapes: flexural (clean x/z pairs), torsional, axial, other, rigid;
in-plane/out-of-plane for plates (energy shares)."""

from __future__ import annotations


import numpy as np

from .elasticity import ElasticModel

from .body_shape import BodyShape

__all__ = ["classify_modes"]


def _energy_labels(model: ElasticModel, full: np.ndarray, shape: BodyShape | None):
    """Labels from kinetic-energy shares (lumped-mass weights, as the beam classifier).

    fractions[:, :3] = shares of the kinetic energy in u_x, u_y, u_z; fractions[:, 3] = the
    share normal to a plate (``plate``) or radial (``sphere``), else 0. A plate mode is
    ``out-of-plane`` when the normal share is >= 1/2, else ``in-plane``; a sphere mode
    ``torsional`` when its radial share is below 2 % (torsional modes of a sphere have
    u_r = 0), else ``spheroidal``; any other body's modes are ``other``.
    """
    W = model.M.diagonal()[0::3]
    U = full.reshape(-1, 3, full.shape[1])
    e = np.einsum("n,ncm->cm", W, U * U)
    total = np.maximum(e.sum(axis=0), 1e-300)
    frac = np.zeros((full.shape[1], 4))
    frac[:, :3] = (e / total).T
    kind = shape.kind if shape is not None else "solid"
    if kind == "plate":
        frac[:, 3] = frac[:, "xyz".index(shape.axis)]
        kinds = tuple("out-of-plane" if f >= 0.5 else "in-plane" for f in frac[:, 3])
    elif kind == "sphere":
        d = model.node_coordinates - shape.centre[None, :]
        rn = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
        ur = np.einsum("nc,ncm->nm", rn, U)
        frac[:, 3] = np.einsum("n,nm->m", W, ur * ur) / total
        kinds = tuple("torsional" if f < 0.02 else "spheroidal" for f in frac[:, 3])
    else:
        kinds = ("other",) * full.shape[1]
    return kinds, frac


# ----------------------------------------------------------------------------- classification


def _section_families(xyz: np.ndarray) -> list[np.ndarray]:
    """Beam-like section motions at nodes: arrays (nnodes, 3, nfields) per family."""
    x, z = xyz[:, 0], xyz[:, 2]
    one, zero = np.ones_like(x), np.zeros_like(x)
    ex = np.stack([one, zero, zero], axis=1)
    ey = np.stack([zero, one, zero], axis=1)
    ez = np.stack([zero, zero, one], axis=1)
    bend_x = np.stack([ex, ey * x[:, None]], axis=2)  # translation x + section rotation about z
    bend_z = np.stack([ez, ey * z[:, None]], axis=2)
    torsion = np.stack([np.stack([z, zero, -x], axis=1)], axis=2)  # rotation about y
    axial = ey[:, :, None]
    return [bend_x, bend_z, torsion, axial]


def _captured(U, W, B, slices):
    """Gram matrices G (m, m) of the slice-wise least-squares projections of modes U onto family B.

    U: (nnodes, 3, m) mode fields, W: (nnodes,) weights, B: (nnodes, 3, nf).
    Returns G with G_ij = sum_s c_s(i)^T (B^T W B)_s c_s(j) (G_ii = captured energy of mode i).
    """
    m = U.shape[2]
    G = np.zeros((m, m))
    for idx in slices:
        Bs = B[idx]  # (ns, 3, nf)
        w = W[idx]
        A = np.einsum("n,nci,ncj->ij", w, Bs, Bs)
        if not np.all(np.isfinite(A)) or np.linalg.cond(A) > 1e12:
            continue
        r = np.einsum("n,nci,ncm->im", w, Bs, U[idx])  # (nf, m)
        G += r.T @ np.linalg.solve(A, r)
    return G


def _axis_frame(axis: int) -> list[int]:
    """Component order (first transverse, axis, second transverse): [0, 1, 2] for the y axis."""
    b, c = [i for i in range(3) if i != axis]
    return [b, axis, c]


def classify_modes(model: ElasticModel, shapes: np.ndarray, *, axis: int = 1, centre=None):
    """Kinetic-energy shares of beam-like section motions, per mode.

    The body is cut into slices normal to y (about half an element thick); in
    each slice the mode is fitted, in the mass-weighted least-squares sense, by
    (a) translation in x with rotation of the section about z, (b) the same in
    z, (c) rotation about y, (d) translation in y. The captured share of the
    kinetic energy is close to 1 for bending, torsional and axial modes of a
    beam-like body and small for section-deforming ("other") modes. Works for
    any body with its axis along y, not only cylinders; ``axis`` (0, 1, 2) and ``centre``
    (a point of the axis, default the origin) classify along another axis, with
    (first transverse, axis, second transverse) in place of (x, y, z).

    Returns
    -------
    fractions : ndarray, shape (n, 4)
        Shares for bending x, bending z, torsion, axial.
    grams : list of ndarray
        The family Gram matrices (used to rotate degenerate pairs).
    """
    U, W, slices, families = _prepare_classification(model, shapes, axis, centre)
    total = np.einsum("n,ncm,ncm->m", W, U, U)
    grams = [_captured(U, W, B, slices) for B in families]
    if model.attachment is not None:
        # the attached body's kinetic energy, per family, in the units of W (the consistent-mass
        # diagonal carries about half the mass: scale by its share of the body's own mass)
        scale = W.sum() / model.M[0::3, 0::3].sum()
        g_body, t_body = model.attachment.family_grams(model.restrict(shapes))
        total = total + scale * t_body
        grams = [G + scale * Gb for G, Gb in zip(grams, g_body)]
    fr = np.stack([np.diag(G) / total for G in grams], axis=1)
    return fr, grams


def _prepare_classification(model, shapes, axis=1, centre=None):
    xyz = model.node_coordinates
    W = model.M.diagonal()[0::3]  # consistent-mass diagonal: positive for P1 and P2
    U = shapes.reshape(-1, 3, shapes.shape[1])
    if axis != 1 or centre is not None:  # the axis' own frame (the magnets' y frame is left as it is)
        perm = _axis_frame(axis)
        xyz = xyz[:, perm] - (0.0 if centre is None else np.asarray(centre)[perm][None, :])
        U = U[:, perm, :]
    y = xyz[:, 1]
    tets = model.mesh.tets[:, :4]
    pts = model.mesh.points
    h = np.mean(np.linalg.norm(pts[tets[:, 0]] - pts[tets[:, 1]], axis=1))
    nsl = int(np.clip(round((y.max() - y.min()) / (0.5 * h)), 2, 400))
    edges = np.linspace(y.min(), y.max(), nsl + 1)
    which = np.clip(np.searchsorted(edges, y, side="right") - 1, 0, nsl - 1)
    slices = [np.flatnonzero(which == s) for s in range(nsl)]
    slices = [s for s in slices if s.size >= 6]
    return U, W, slices, _section_families(xyz)


def _classify_and_clean(model, full, lam, rtol, axis=1, centre=None):
    fr, grams = classify_modes(model, full, axis=axis, centre=centre)
    n = lam.size
    bend = fr[:, 0] + fr[:, 1]
    # rotate degenerate bending pairs so that one is pure x, one pure z
    i = 0
    while i < n - 1:
        close = abs(lam[i + 1] - lam[i]) <= 2 * rtol * max(abs(lam[i]), 1e-300)
        if close and bend[i] > 0.5 and bend[i + 1] > 0.5:
            Gx = grams[0][np.ix_([i, i + 1], [i, i + 1])]
            _, V = np.linalg.eigh(0.5 * (Gx + Gx.T))
            V = V[:, ::-1]  # first column: most x-like combination
            full[:, [i, i + 1]] = full[:, [i, i + 1]] @ V
            i += 2
        else:
            i += 1
    fr, _ = classify_modes(model, full, axis=axis, centre=centre)
    K = model.K
    lam = np.einsum("ij,ij->j", full, K @ full)
    order = np.argsort(lam)
    full, lam, fr = full[:, order], lam[order], fr[order]
    kinds, pol = [], []
    for f in fr:
        b = f[0] + f[1]
        best = max((b, "flexural"), (f[2], "torsional"), (f[3], "axial"))
        kind = best[1] if best[0] >= 0.5 else "other"
        kinds.append(kind)
        if kind == "flexural":
            first, _, second = ("xyz"[i] for i in _axis_frame(axis))
            pol.append(first if f[0] >= 0.9 * b else second if f[1] >= 0.9 * b else "mixed")
        else:
            pol.append(None)
    return full, lam, tuple(kinds), tuple(pol), fr
