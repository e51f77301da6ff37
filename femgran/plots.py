"""Figures. Computation lives elsewhere: these functions take results and return Axes.

matplotlib is imported here only, and through its object-oriented API (no pyplot
state, no GUI backend needed).
"""

from __future__ import annotations

import numpy as np

__all__ = ["POLARISATION_COLOURS", "plot_dispersion", "plot_participation", "plot_complex_bands",
           "plot_chain_spectrum", "paper_layout_figure", "dispersion_figure", "save_figure"]

#: Colour of a branch by its dominant motion (the paper's Pos. 1/2/3 colours for u_x/u_y/u_z).
POLARISATION_COLOURS = {"u_x": "black", "u_y": "tab:red", "u_z": "tab:green", "phi": "tab:blue"}


def _category(label: str) -> str:
    dof = label.split(":")[-1]
    return "phi" if dof.startswith("phi") else dof


def plot_dispersion(dispersion, plane: str, ax=None, *, gaps: bool = True, zgv: bool = True):
    """Draw one plane's bands (f in kHz against k in pi/a) on ``ax``.

    Branches are followed by eigenvector overlap and coloured segment by segment
    by the dominant kinetic-energy share (u_x, u_y, u_z or a rotation); gaps are
    shaded grey and ZGV points marked.

    Parameters
    ----------
    dispersion : femgran.lattice.Dispersion
    plane : str
        ``"sagittal"`` or ``"horizontal"`` (or another block name).
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.axes.Axes
    """
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    if ax is None:
        ax = Figure(figsize=(4, 5)).add_subplot()
    b = dispersion.bands.in_plane(plane)
    x = b.k_pi_over_a
    fk = b.connected_frequencies() / 1e3
    cats = [_category(lbl) for lbl in b.dof_labels]
    pol = np.take_along_axis(b.polarisation, b.connection[:, None, :], axis=2)
    for j in range(fk.shape[1]):
        share = {c: pol[:, [i for i, ci in enumerate(cats) if ci == c], j].sum(axis=1)
                 for c in POLARISATION_COLOURS}
        names = list(share)
        dom = np.array(names)[np.argmax(np.stack([share[c] for c in names]), axis=0)]
        pts = np.column_stack([x, fk[:, j]])
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        colours = [POLARISATION_COLOURS[d] for d in dom[:-1]]
        ax.add_collection(LineCollection(segs, colors=colours, linewidths=1.8))
    top = 1.05 * fk.max() if fk.size else 1.0
    if gaps:
        for lo, hi in dispersion.gaps.get(plane, []):
            ax.axhspan(lo / 1e3, min(hi / 1e3, top), color="0.85", zorder=0)
    if zgv:
        for z in dispersion.zgv.get(plane, []):
            ax.plot(z.k_pi_over_a, z.f_Hz / 1e3, "o", mfc="none", mec="tab:orange", ms=8, mew=2)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, top)
    ax.set_xlabel("k (π/a)")
    ax.set_ylabel("f (kHz)")
    ax.set_title(plane)
    handles = [Line2D([], [], color=c, lw=2, label=("φ" if n == "phi" else n))
               for n, c in POLARISATION_COLOURS.items()]
    if dispersion.zgv.get(plane):
        handles.append(Line2D([], [], ls="none", marker="o", mfc="none", mec="tab:orange", label="ZGV"))
    ax.legend(handles=handles, loc="lower right", fontsize=7, framealpha=0.9)
    return ax


def plot_participation(dispersion, plane: str, participation, ax=None, *, f_magnet_Hz: float | None = None):
    """Bands of one plane coloured by the magnet's share of the kinetic energy (0 bead .. 1 magnet).

    ``participation``: (nk, nb) array over all bands (femgran.coupled.magnet_participation);
    the magnet's own first flexural frequency is drawn dashed.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    if ax is None:
        ax = Figure(figsize=(4, 5)).add_subplot()
    cols = dispersion.bands.plane_columns(plane)
    b = dispersion.bands.in_plane(plane)
    x = b.k_pi_over_a
    fk = b.connected_frequencies() / 1e3
    pp = np.take_along_axis(participation[:, cols], b.connection, axis=1)
    lc = None
    for j in range(fk.shape[1]):
        pts = np.column_stack([x, fk[:, j]])
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        lc = LineCollection(segs, cmap="plasma", norm=None, linewidths=1.8)
        lc.set_array(0.5 * (pp[:-1, j] + pp[1:, j]))
        lc.set_clim(0, 1)
        ax.add_collection(lc)
    for lo, hi in dispersion.gaps.get(plane, []):
        ax.axhspan(lo / 1e3, hi / 1e3, color="0.88", zorder=0)
    if f_magnet_Hz:
        ax.axhline(f_magnet_Hz / 1e3, color="tab:cyan", ls="--", lw=1, label="magnet f_flex1")
        ax.legend(loc="lower right", fontsize=7)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.05 * fk.max())
    ax.set_xlabel("k (π/a)")
    ax.set_ylabel("f (kHz)")
    ax.set_title(f"{plane}: coupled to the magnet")
    if lc is not None:
        ax.figure.colorbar(lc, ax=ax, label="magnet participation")
    return ax


def plot_complex_bands(cb, axes=None, gaps=()):
    """Re k and Im k (units of pi/a) against frequency on two Axes; returns them.

    ``cb``: femgran.lattice.ComplexBands. Propagating roots (Im k = 0) are drawn in black on
    the Re k panel; evanescent ones in grey there and by Im k on the other panel.
    """
    from matplotlib.figure import Figure

    if axes is None:
        axes = Figure(figsize=(7, 4.5), layout="constrained").subplots(1, 2, sharey=True)
    ax_re, ax_im = axes
    for f, kk in zip(cb.f_Hz, cb.k_pi_over_a()):
        prop = np.abs(kk.imag) < 1e-7
        ax_re.plot(kk.real[prop], np.full(prop.sum(), f / 1e3), ".", color="black", ms=2)
        ax_re.plot(kk.real[~prop], np.full((~prop).sum(), f / 1e3), ".", color="0.7", ms=1.5)
        ax_im.plot(kk.imag[~prop], np.full((~prop).sum(), f / 1e3), ".", color="tab:red", ms=1.5)
    for ax in axes:
        for lo, hi in gaps:
            ax.axhspan(lo / 1e3, hi / 1e3, color="0.9", zorder=0)
    ax_re.set_xlim(0, 1)
    ax_re.set_xlabel("Re k (π/a)")
    ax_im.set_xlabel("Im k (π/a)")
    ax_im.set_xlim(0, 2)
    ax_re.set_ylabel("f (kHz)")
    return axes


def plot_chain_spectrum(spectrum, ax=None, gaps=(), axes_shown=None):
    """Velocity of the last bead against frequency (semilog), gaps shaded; returns the Axes."""
    from matplotlib.figure import Figure

    if ax is None:
        ax = Figure(figsize=(4, 5)).add_subplot()
    for lo, hi in gaps:
        ax.axhspan(lo / 1e3, hi / 1e3, color="0.85", zorder=0)
    colours = {"x": "black", "y": "tab:red", "z": "tab:green"}
    for a in axes_shown or [spectrum.drive]:
        ax.semilogx(spectrum.velocity[a], spectrum.f_Hz / 1e3, color=colours[a], lw=1, label=f"v_{a}")
    ax.set_xlabel("|v| last bead (m/s/N)")
    ax.set_title(f"{spectrum.n_beads} beads, drive {spectrum.drive}")
    ax.legend(fontsize=7, loc="lower right")
    return ax


def paper_layout_figure(dispersion, spectra_by_plane: dict, title: str | None = None):
    """The paper's layout: per plane, the dispersion beside the 5- and 15-bead spectra.

    ``spectra_by_plane``: {"sagittal": [ChainSpectrum (5 beads), ChainSpectrum (15 beads)], ...}.
    """
    from matplotlib.figure import Figure

    planes = list(spectra_by_plane)
    fig = Figure(figsize=(11, 4.6 * len(planes)), layout="constrained")
    grid = fig.subplots(len(planes), 3, squeeze=False, sharey="row")
    for row, p in zip(grid, planes):
        plot_dispersion(dispersion, p, row[0])
        for ax, sp in zip(row[1:], spectra_by_plane[p]):
            plot_chain_spectrum(sp, ax, gaps=dispersion.gaps.get(p, []))
    if title:
        fig.suptitle(title)
    return fig


def dispersion_figure(dispersion, planes=None, title: str | None = None):
    """A figure with the planes' dispersion side by side; returns the Figure."""
    from matplotlib.figure import Figure

    planes = list(planes or dispersion.gaps.keys())
    fig = Figure(figsize=(4.2 * len(planes), 5), layout="constrained")
    axes = fig.subplots(1, len(planes), squeeze=False)[0]
    for ax, p in zip(axes, planes):
        plot_dispersion(dispersion, p, ax)
    if title:
        fig.suptitle(title)
    return fig


def save_figure(fig, path, dpi: int = 120):
    """Save a Figure as PNG atomically (temporary file, then rename)."""
    import io

    from ._io import atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return atomic_write_bytes(path, buf.getvalue())
