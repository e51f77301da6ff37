"""Figures. Computation lives elsewhere: these functions take results and return Axes.

matplotlib is imported here only, and through its object-oriented API (no pyplot
state, no GUI backend needed).
"""

from __future__ import annotations

import io

import numpy as np

from .. import paper
from .._io import atomic_write_bytes

__all__ = ["POLARISATION_COLOURS", "plot_dispersion", "plot_participation", "plot_complex_bands",
           "plot_chain_spectrum", "paper_layout_figure", "dispersion_figure", "plot_hypothesis_map",
           "plot_gap_edges", "plot_convergence", "convergence_figure", "chain_spectrum_figure", "save_figure",
           "plot_array_forces", "array_force_figure"]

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
    # the legend names only the motions this plane has, rotations by their axes (φ_z; φ_x, φ_y)
    rotations = sorted({lbl.split(":")[-1].replace("phi_", "φ_") for lbl in b.dof_labels
                        if lbl.split(":")[-1].startswith("phi")})
    handles = [Line2D([], [], color=c, lw=2, label=(", ".join(rotations) if n == "phi" else n))
               for n, c in POLARISATION_COLOURS.items() if n in cats]
    if dispersion.zgv.get(plane):
        handles.append(Line2D([], [], ls="none", marker="o", mfc="none", mec="tab:orange", label="ZGV"))
    ax.legend(handles=handles, loc="lower right", fontsize=7, framealpha=0.9)
    return ax


def plot_participation(dispersion, plane: str, participation, ax=None, *, f_magnet_Hz: float | None = None,
                       f_max_Hz: float | None = None):
    """Bands of one plane coloured by the magnet's share of the kinetic energy (0 bead .. 1 magnet).

    ``participation``: (nk, nb) array over all bands (femgran.coupled.magnet_participation);
    the magnet's own first flexural frequency is drawn dashed. ``f_max_Hz``: top of the
    frequency axis (default: above the highest band).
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
    ax.set_ylim(0, f_max_Hz / 1e3 if f_max_Hz else 1.05 * fk.max())
    ax.set_xlabel("k (π/a)")
    ax.set_ylabel("f (kHz)")
    ax.set_title(f"{plane}: coupled to the magnet")
    if lc is not None:
        ax.figure.colorbar(lc, ax=ax, label="magnet participation")
    return ax


#: Colours of a plane's roots in complex-band plots: (propagating, evanescent, gap shading).
PLANE_COLOURS = {"sagittal": ("black", "0.65", "0.88"), "horizontal": ("tab:blue", "lightsteelblue", "#dde8f4")}


def plot_complex_bands(cb, axes=None, gaps=(), plane=None):
    """Re k and Im k (units of pi/a) against frequency on two Axes; returns them.

    ``cb``: femgran.lattice.ComplexBands. Propagating roots (Im k = 0) are drawn dark on
    the Re k panel; evanescent ones light there and by Im k on the other panel, in the
    colours of ``plane`` (:data:`PLANE_COLOURS`; sagittal's when None); ``gaps`` shaded.
    """
    from matplotlib.figure import Figure

    if axes is None:
        axes = Figure(figsize=(7, 4.5), layout="constrained").subplots(1, 2, sharey=True)
    ax_re, ax_im = axes
    # one scatter per kind over all frequencies (a plot call per frequency is slow)
    f = np.concatenate([np.full(kk.size, fi / 1e3) for fi, kk in zip(cb.f_Hz, cb.k_pi_over_a())])
    k = np.concatenate(cb.k_pi_over_a()) if len(cb.k) else np.zeros(0, complex)
    prop = np.abs(k.imag) < 1e-7
    dark, light, shade = PLANE_COLOURS.get(plane or "sagittal", PLANE_COLOURS["sagittal"])
    ax_re.plot(k.real[prop], f[prop], ".", color=dark, ms=2)
    ax_re.plot(k.real[~prop], f[~prop], ".", color=light, ms=1.5)
    ax_im.plot(k.imag[~prop], f[~prop], ".", color=dark if plane else "tab:red", ms=1.5)
    top = float(cb.f_Hz.max()) / 1e3 if len(cb.f_Hz) else 1.0
    for ax in axes:
        for lo, hi in gaps:
            if lo / 1e3 < top:
                ax.axhspan(lo / 1e3, min(hi / 1e3, top), color=shade, zorder=0, alpha=0.8)
        ax.set_ylim(0, top)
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


def paper_layout_figure(dispersion, spectra_by_plane: dict, title: str | None = None,
                        f_max_Hz: float | None = None):
    """The paper's layout: per plane, the dispersion beside the 5- and 15-bead spectra.

    ``spectra_by_plane``: {"sagittal": [ChainSpectrum (5 beads), ChainSpectrum (15 beads)], ...};
    ``f_max_Hz``: top of the shared frequency axis (default: the dispersion's).
    """
    from matplotlib.figure import Figure

    planes = list(spectra_by_plane)
    fig = Figure(figsize=(11, 4.6 * len(planes)), layout="constrained")
    grid = fig.subplots(len(planes), 3, squeeze=False, sharey="row")
    for row, p in zip(grid, planes):
        plot_dispersion(dispersion, p, row[0])
        for ax, sp in zip(row[1:], spectra_by_plane[p]):
            plot_chain_spectrum(sp, ax, gaps=dispersion.gaps.get(p, []))
        if f_max_Hz:
            row[0].set_ylim(0, f_max_Hz / 1e3)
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


def plot_hypothesis_map(D_mm, H_mm, gap_edge_Hz, f_flex1_Hz, ax=None, *,
                        measured_Hz: float = paper.MEASURED_GAP_EDGE_HZ,
                        f_contour_Hz: float = paper.TALL_FLEX1_HZ, magnets=()):
    """Predicted gap edge over (D, H) with the contours f_flex1 = ``f_contour_Hz`` and edge = ``measured_Hz``.

    ``gap_edge_Hz``, ``f_flex1_Hz``: arrays of shape (len(D_mm), len(H_mm)); H on a log
    axis. ``magnets``: (name, D_mm, H_mm) to mark. Returns the Axes.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    if ax is None:
        ax = Figure(figsize=(6.4, 5), layout="constrained").add_subplot()
    D, H = np.asarray(D_mm, float), np.asarray(H_mm, float)
    E = np.asarray(gap_edge_Hz, float).T / 1e3  # rows: H, columns: D
    F1 = np.asarray(f_flex1_Hz, float).T
    cs = ax.contourf(D, H, E, levels=14, cmap="viridis")
    ax.figure.colorbar(cs, ax=ax, label="predicted lower gap edge (kHz), Hertz contact on the FEM magnet")
    handles = []
    if F1.min() < f_contour_Hz < F1.max():
        ax.contour(D, H, np.log(F1), levels=[np.log(f_contour_Hz)], colors="white", linestyles="--", linewidths=2)
        handles.append(Line2D([], [], color="white", ls="--", lw=2, label=f"f_flex1 = {f_contour_Hz / 1e3:g} kHz"))
    if E.min() < measured_Hz / 1e3 < E.max():
        ax.contour(D, H, E, levels=[measured_Hz / 1e3], colors="red", linewidths=2)
        handles.append(Line2D([], [], color="red", lw=2, label=f"gap edge = {measured_Hz:g} Hz (measured)"))
    for name, d, h in magnets:
        ax.plot(d, h, "o", mfc="white", mec="black", ms=7, clip_on=False, zorder=5)
        ax.annotate(name, (d, h), textcoords="offset points", xytext=(6, 4), color="white", fontsize=9,
                    fontweight="bold")
    from matplotlib.ticker import FixedLocator, NullLocator, ScalarFormatter

    ax.set_yscale("log")
    ax.yaxis.set_major_locator(FixedLocator(H))
    ax.yaxis.set_minor_locator(NullLocator())
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.set_xticks(D)
    ax.set_xlabel("magnet diameter D (mm)")
    ax.set_ylabel("magnet height H (mm)")
    if handles:
        leg = ax.legend(handles=handles, loc="lower right", fontsize=8, facecolor="0.3", framealpha=0.8)
        for t in leg.get_texts():
            t.set_color("white")
    return ax


def plot_gap_edges(names, edges: dict, ax=None, *, measured_Hz: float = paper.MEASURED_GAP_EDGE_HZ):
    """Grouped bars of predicted gap edges per magnet; ``edges[label] = [edge per magnet]`` [Hz].

    A label containing "diagnostic" is drawn hatched and pale (not what a verdict uses); a NaN value
    (not computed) leaves its bar out.
    """
    from matplotlib.figure import Figure

    if ax is None:
        ax = Figure(figsize=(6.4, 4), layout="constrained").add_subplot()
    x = np.arange(len(names))
    width = 0.8 / max(len(edges), 1)
    for i, (label, vals) in enumerate(edges.items()):
        v = np.asarray(vals, float)
        diag = "diagnostic" in label
        bars = ax.bar(x + (i - (len(edges) - 1) / 2) * width, np.nan_to_num(v, nan=0.0), width, label=label,
                      hatch="//" if diag else None, alpha=0.45 if diag else 1.0)
        ax.bar_label(bars, labels=["" if not np.isfinite(e) else f"{e:.0f}" for e in v], fontsize=7)
    ax.axhline(measured_Hz, color="red", lw=1.5, ls="--", label=f"measured {measured_Hz:g} Hz")
    ax.set_xticks(x, names)
    ax.set_ylabel("lower sagittal gap edge (Hz)")
    top = max([measured_Hz] + [float(np.nanmax(np.asarray(v, float))) for v in edges.values()
                               if np.isfinite(np.asarray(v, float)).any()])
    ax.set_ylim(0, 1.3 * top)  # room for the legend above the bars
    ax.legend(fontsize=7, ncols=2, loc="upper center")
    return ax


def plot_convergence(study, ax=None):
    """Log–log relative error against wall time, per element order and mode kind; returns the Axes.

    ``study``: a :class:`femgran.fem.convergence.ConvergenceStudy`.
    """
    from matplotlib.figure import Figure

    if ax is None:
        ax = Figure(figsize=(6, 4.5), layout="constrained").add_subplot()
    markers = {1: "s", 2: "o"}
    colours = {"flexural": "tab:blue", "torsional": "tab:red", "axial": "tab:green"}
    for order in sorted({lv.element_order for lv in study.levels}):
        lv = [x for x in study.levels if x.element_order == order]
        for kind in study.reference_Hz:
            pts = [(x.wall_s["total"], study.error(x, kind)) for x in lv if kind in x.f_Hz]
            pts = [(t, e) for t, e in pts if e > 0]
            if pts:
                t, e = zip(*pts)
                ax.loglog(t, e, marker=markers.get(order, "x"), color=colours[kind], label=f"P{order} {kind}")
        if "torsional" in study.exact_Hz:
            pts = [(x.wall_s["total"], study.error(x, "torsional", "exact")) for x in lv if "torsional" in x.f_Hz]
            t, e = zip(*pts)
            ax.loglog(t, e, ls=":", marker=markers.get(order, "x"), color="k", label=f"P{order} torsional vs exact")
    ax.axhline(1e-4, color="0.6", lw=0.8)
    ax.axhline(1e-3, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel("wall time (s): mesh + assembly + solve")
    ax.set_ylabel("relative error")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    return ax


def convergence_figure(study, title: str = ""):
    """The convergence plot as a Figure with a title (``femgran convergence --out``)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 4.8), layout="constrained")
    plot_convergence(study, fig.add_subplot())
    if title:
        fig.suptitle(title)
    return fig


def chain_spectrum_figure(spectrum, gaps=(), velocity_unit: str = "m/s per N"):
    """|v| of the last bead along x, y, z against f (semilog), predicted gaps shaded; returns the Figure."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.add_subplot()
    for lo, hi in gaps:
        ax.axvspan(lo / 1e3, hi / 1e3, color="0.85")
    f = spectrum.f_Hz
    for a, c in zip("xyz", ("black", "tab:red", "tab:green")):
        if a in spectrum.velocity:
            ax.semilogy(f / 1e3, spectrum.velocity[a], color=c, lw=1, label=f"v_{a}")
    ax.set_xlabel("f (kHz)")
    ax.set_ylabel(f"|v| of the last bead ({velocity_unit})")
    ax.set_title(f"{spectrum.n_beads} beads, drive {spectrum.drive}, loss factor {spectrum.loss_factor:g}")
    ax.legend(fontsize=8)
    return fig


def plot_array_forces(table, polarity: str, ax=None, *, F_N: float = paper.F_N, F0_N: float = paper.F0_N,
                      tolerance_N: float = 0.15):
    """The measured forces' bands over (D, H) for one polarity of an ArrayForceTable.

    F (bead onto magnet) in blue and F0 (bead on bead) in red: each measured value as a solid
    contour with its +-``tolerance_N`` band dashed; grid points marked. Where a blue and a red band
    cross, both measured forces hold (at that polarity). Returns the Axes.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    if ax is None:
        ax = Figure(figsize=(5.5, 4.5), layout="constrained").add_subplot()
    p = table.polarities.index(polarity)
    D, H = np.asarray(table.D_m) * 1e3, np.asarray(table.H_m) * 1e3
    HH, DD = np.meshgrid(H, D)
    handles = []
    for name, grid, level, colour in (("F", table.F_N[p], F_N, "tab:blue"), ("F0", table.F0_N[p], F0_N, "tab:red")):
        z = np.asarray(grid, dtype=float)
        if not np.isfinite(z).any() or len(D) < 2 or len(H) < 2:
            continue
        levels = sorted({level - tolerance_N, level, level + tolerance_N})
        if np.nanmin(z) < level < np.nanmax(z):
            ax.contour(DD, HH, z, levels=levels, colors=colour, linestyles=["--", "-", "--"], linewidths=[0.8, 1.6, 0.8])
        handles.append(Line2D([], [], color=colour, label=f"{name} = {level:g} ± {tolerance_N:g} N "
                                                          f"(computed {np.nanmin(z):.3g} to {np.nanmax(z):.3g} N)"))
    ax.plot(DD.ravel(), HH.ravel(), ".", color="0.6", ms=3)
    from matplotlib.ticker import ScalarFormatter

    ax.set(xlabel="magnet diameter D [mm]", ylabel="magnet height H [mm]", yscale="log",
           title=f"{polarity} polarity, {table.beads} beads")
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.legend(handles=handles, loc="best", fontsize="small")
    return ax


def array_force_figure(table, **kw):
    """One panel per polarity of :func:`plot_array_forces` (a Figure)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.5 * len(table.polarities), 4.5), layout="constrained")
    for i, pol in enumerate(table.polarities):
        plot_array_forces(table, pol, fig.add_subplot(1, len(table.polarities), i + 1), **kw)
    return fig


#: One colour per hypothesis of the joint test.
HYPOTHESIS_COLOURS = {"H0": "tab:gray", "H1": "tab:red", "H2": "tab:green", "H3": "tab:purple"}


def plot_joint_map(D_mm, H_mm, F_N, F0_N, F_ok, F0_ok, bands: dict, polarity: str, ax=None, *,
                   F_measured_N: float = paper.F_N, F0_measured_N: float = paper.F0_N, legend: bool = True):
    """The joint test's (D, H) map at one polarity: each measurement's band and each hypothesis's region.

    ``F_N``, ``F0_N``, ``F_ok``, ``F0_ok``: (nD, nH) on the fine grid. ``bands[name]`` is a dict of boolean
    (nD, nH) masks of one hypothesis (any support and drive): ``fit`` (where its fitted quantity holds: the
    edge for Hertz contact, λ in its plausible range for rough contact, with ``fit_label``), ``dip``,
    ``region`` (every measurement) and ``free`` (every measurement but the forces). The forces' bands are
    shaded with the measured level's line; a hypothesis's fit band is outlined dashed, its dip band dotted,
    its region filled and its region without the forces hatched. Returns the Axes; the legend's handles are
    on ``ax.joint_handles``.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if ax is None:
        from matplotlib.figure import Figure

        ax = Figure(figsize=(6, 5)).add_subplot()
    D, H = np.asarray(D_mm), np.asarray(H_mm)
    X, Y = np.meshgrid(D, H, indexing="ij")
    handles = []
    for ok, val, level, colour, label in ((F_ok, F_N, F_measured_N, "tab:blue", "F"),
                                          (F0_ok, F0_N, F0_measured_N, "tab:orange", "F0")):
        ok = np.asarray(ok, float)
        if ok.any():
            ax.contourf(X, Y, ok, levels=[0.5, 1.5], colors=[colour], alpha=0.25)
        val = np.asarray(val, float)
        if np.nanmin(val) < level < np.nanmax(val):
            ax.contour(X, Y, val, levels=[level], colors=[colour], linewidths=1.4)
        handles.append(Patch(facecolor=colour, alpha=0.35, edgecolor=colour,
                             label=f"{label} = {level:g} N within its tolerance (solid line: the model's {level:g} N)"))
    for name, b in bands.items():
        c = HYPOTHESIS_COLOURS.get(name, "k")
        for mask, style in ((b["fit"], "--"), (b["dip"], ":")):
            m = np.asarray(mask, float)
            if 0 < m.sum() < m.size:
                ax.contour(X, Y, m, levels=[0.5], colors=[c], linestyles=style, linewidths=1.1)
        free = np.asarray(b["free"], float)
        if free.any():
            ax.contourf(X, Y, free, levels=[0.5, 1.5], colors="none", hatches=["////"])
            ax.contour(X, Y, free, levels=[0.5], colors=[c], linewidths=1.6)
        reg = np.asarray(b["region"], float)
        if reg.any():
            ax.contourf(X, Y, reg, levels=[0.5, 1.5], colors=[c], alpha=0.6)
        what = b.get("what") or ("meets every measurement (filled)" if reg.any() else
                                  "meets all but the forces (hatched)" if free.any() else "meets them nowhere")
        handles.append(Line2D([], [], color=c, ls="--", label=f"{name}: {b['fit_label']} (dashed), dip (dotted); {what}"))
    ax.set_yscale("log")
    ax.set_xlabel("magnet diameter D (mm)")
    ax.set_ylabel("tall magnet height H (mm)")
    ax.set_title(f"{polarity} polarity", fontsize=10)
    if legend:
        ax.legend(handles=handles, fontsize=6.5, loc="upper left", framealpha=0.85)
    ax.joint_handles = handles
    return ax


def figure_png(fig, dpi: int = 120) -> bytes:
    """A Figure's PNG file content."""
    buf = io.BytesIO()
    # zlib level 1: a third of the encoding time of the default 6, for files ~1.3x larger
    fig.savefig(buf, format="png", dpi=dpi, pil_kwargs={"compress_level": 1})
    return buf.getvalue()


def save_figure(fig, path, dpi: int = 120):
    """Save a Figure as PNG atomically (temporary file, then rename)."""
    return atomic_write_bytes(path, figure_png(fig, dpi))
