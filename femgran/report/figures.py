"""The report's figures: builders (results in, a Figure out) and the renderer that draws them.

Every figure femgran writes is built in this package: the panels in
:mod:`femgran.report.plots`, the report's composite figures here (registered in
:data:`BUILDERS` by name, so a helper process can be handed a job by name).

Given a result cache, the renderer keeps each figure's PNG under the digest of its builder, its
inputs, femgran's source and matplotlib's version (:func:`femgran._codec.memo_key`): a warm
run writes the same bytes without drawing (matplotlib's PNGs carry no date).
"""

from __future__ import annotations

import concurrent.futures as cf
import io
import multiprocessing as mp
import os
from pathlib import Path

import numpy as np

from .._codec import memo_key
from .._io import atomic_write_bytes
from .._parallel import die_with_parent, kill_workers
from . import plots
from .plots import figure_png

#: The cache kind of rendered figures.
FIGURE_KIND = "figure"
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

__all__ = ["FigureRenderer", "BUILDERS", "gap_edge_figure", "map_figure", "coupled_figure", "complex_figure",
           "percent", "explanations_figure", "joint_map_figure"]


def percent(x) -> str:
    """A relative error as a short percentage ("–" for None)."""
    return "–" if x is None else f"{100 * x:.2g} %"


def gap_edge_figure(names, bars, measured, fem_error=None):
    """Grouped bars of the predicted gap edges per magnet, the measured edge dashed."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4), layout="constrained")
    ax = plots.plot_gap_edges(names, bars, fig.add_subplot(), measured_Hz=measured)
    ax.set_title("predicted lower sagittal gap edge"
                 + (f"; FEM discretisation error ≤ {percent(fem_error)}" if fem_error is not None else ""),
                 fontsize=10)
    return fig


def map_figure(mp_, measured, magnets):
    """The (D, H) map of the predicted edge (a :class:`~femgran.study.hypothesis.HypothesisMap`)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.8, 5.2))
    ax = plots.plot_hypothesis_map(mp_.D_mm, mp_.H_mm, mp_.gap_edge_Hz, mp_.f_flex1_Hz, fig.add_subplot(),
                                   measured_Hz=measured, f_contour_Hz=mp_.contour_f_flex1_Hz, magnets=magnets)
    err = max((c.gap_edge_diff_rel for c in mp_.checks.values()), default=None)
    ax.set_title("gap edge over magnet geometry" + (f" (map mesh error ≤ {percent(err)})" if err is not None else ""),
                 fontsize=10)
    return fig


def coupled_figure(disp, part, planes, f_flex1_Hz, title, f_max_Hz=None):
    """Coupled bands per plane coloured by the magnet's participation."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.6 * len(planes), 5))  # no layout engine: colorbars made under one cannot leave it
    for ax, p in zip(fig.subplots(1, len(planes), squeeze=False)[0], planes):
        plots.plot_participation(disp, p, part, ax, f_magnet_Hz=f_flex1_Hz, f_max_Hz=f_max_Hz)
    fig.suptitle(title, fontsize=10)
    return fig


def complex_figure(cbs, gaps, f_flex1_errors=None):
    """Re k and Im k per substrate (rigid, each FEM magnet), one row each, the planes in their colours.

    ``cbs``: substrate -> plane -> ComplexBands; ``gaps``: substrate -> plane -> [(lo, hi)] shaded.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    fig = Figure(figsize=(7.5, 3.6 * len(cbs)), layout="constrained")
    grid = fig.subplots(len(cbs), 2, squeeze=False, sharey=True)
    for row, (name, by_plane) in zip(grid, cbs.items()):
        for plane, cb in by_plane.items():
            plots.plot_complex_bands(cb, row, gaps=(gaps.get(name) or {}).get(plane, ()), plane=plane)
        err = (f_flex1_errors or {}).get(name)
        label = "rigid magnet" if name == "rigid" else f"FEM magnet {name}" + (
            f" (f_flex1 ± {percent(err)})" if err is not None else "")
        row[0].set_title(f"{label}: Re k", fontsize=9)
        row[1].set_title("Im k", fontsize=9)
    planes = sorted({p for by in cbs.values() for p in by}, key=lambda p: p != "sagittal")
    grid[0][0].legend(handles=[Line2D([], [], ls="none", marker="o", color=plots.PLANE_COLOURS[p][0], label=p)
                               for p in planes], fontsize=7, loc="upper right")
    return fig


def explanations_figure(shows, edge_Hz, dip_Hz, measured_gaps, f_range_Hz):
    """Each hypothesis's predicted spectra (one panel per chain length) and lattice gaps on the measured features.

    ``shows``: (label, gaps, f, {beads: |v|}) per hypothesis; measured edge and dip as
    vertical lines, the measured gaps shaded grey; each hypothesis's lattice gaps as a
    bar of its colour above the spectra.
    """
    import numpy as np
    from matplotlib.figure import Figure

    beads = sorted({n for _, _, _, sp in shows for n in sp})
    fig = Figure(figsize=(7.5, 2.9 * max(len(beads), 1) + 0.9), layout="constrained")
    axes = fig.subplots(max(len(beads), 1), 1, squeeze=False, sharex=True)[:, 0]
    colors = ["0.25", "tab:red", "tab:blue", "tab:green", "tab:purple"]
    for ax, n in zip(axes, beads):
        for lo, hi in measured_gaps:
            ax.axvspan(lo, hi, color="0.88", zorder=0)
        top = []
        for i, (label, gaps, f, sp) in enumerate(shows):
            if n not in sp:
                continue
            # each relative to its own top: a force and a displacement drive have different units
            L = 20 * np.log10(np.maximum(sp[n] / sp[n].max(), 1e-300))
            ax.plot(f, L, color=colors[i % len(colors)], lw=0.9, label=label)
            top.append(L.max())
        ymax = max(top, default=0.0) + 6
        for i, (label, gaps, f, sp) in enumerate(shows):
            for lo, hi in gaps:
                ax.plot([lo, min(hi, f_range_Hz[1])], [ymax + 4 * i] * 2, color=colors[i % len(colors)], lw=3,
                        solid_capstyle="butt")
        if edge_Hz:
            ax.axvline(edge_Hz, color="k", ls="--", lw=0.8)
        if dip_Hz:
            ax.axvline(dip_Hz, color="k", ls=":", lw=0.8)
        ax.set_ylabel(f"{n} beads: |v_x| (dB re max)", fontsize=9)
        ax.set_ylim(max(-120.0, ax.get_ylim()[0]), ymax + 4 * len(shows) + 4)
        ax.set_xlim(*f_range_Hz)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles, _ = axes[0].get_legend_handles_labels()
    handles += [Line2D([], [], color="0.4", lw=3, label="a hypothesis's infinite-lattice gaps (bar, its colour)"),
                Patch(color="0.88", label="the paper's fitted rigid model's gaps (a model claim)"),
                Line2D([], [], color="k", ls="--", lw=0.8, label=f"measured edge {edge_Hz:g} Hz" if edge_Hz else
                       "measured edge"),
                Line2D([], [], color="k", ls=":", lw=0.8, label=f"measured dip {dip_Hz:g} Hz" if dip_Hz else
                       "measured dip")]
    axes[0].legend(handles=handles, fontsize=6.5, loc="lower right", framealpha=0.9)
    axes[-1].set_xlabel("frequency (Hz)")
    fig.suptitle("each hypothesis's predicted spectrum (normalised to its own maximum) and its lattice gaps",
                 fontsize=9)
    return fig


def joint_map_figure(D_mm, H_mm, polarities, F_N, F0_N, F_ok, F0_ok, bands_by_polarity):
    """The joint test's (D, H) map, one panel per polarity (:func:`femgran.report.plots.plot_joint_map`)."""
    from matplotlib.figure import Figure

    n = len(polarities)
    fig = Figure(figsize=(5.6 * n, 6.4))
    ax = None
    for p, (ax, pol) in enumerate(zip(fig.subplots(1, n, squeeze=False)[0], polarities)):
        plots.plot_joint_map(D_mm, H_mm, F_N[p], F0_N[p], F_ok[p], F0_ok[p], bands_by_polarity[p], pol, ax,
                             legend=False)
    fig.legend(handles=ax.joint_handles, loc="lower center", ncol=2, fontsize=7, frameon=False)
    fig.suptitle("where each measurement holds, and where each explanation meets all of them (any support, drive)",
                 fontsize=10)
    return fig


#: The builders a figure job may name, with their fixed margins (fractions of the figure),
#: checked by eye on the paper's study.
BUILDERS = {
    "joint_map_figure": (joint_map_figure, dict(left=0.07, right=0.98, bottom=0.27, top=0.91, wspace=0.2)),
    "paper_layout_figure": (plots.paper_layout_figure,
                            dict(left=0.065, right=0.985, bottom=0.11, top=0.86, wspace=0.22)),
    "dispersion_figure": (plots.dispersion_figure, dict(left=0.08, right=0.98, bottom=0.1, top=0.87, wspace=0.25)),
    "coupled_figure": (coupled_figure, dict(left=0.065, right=0.96, bottom=0.1, top=0.87, wspace=0.45)),
    "complex_figure": (complex_figure, dict(left=0.09, right=0.98, bottom=0.05, top=0.97, wspace=0.08, hspace=0.4)),
    "map_figure": (map_figure, dict(left=0.1, right=0.97, bottom=0.1, top=0.93)),
    "gap_edge_figure": (gap_edge_figure, dict(left=0.12, right=0.98, bottom=0.08, top=0.91)),
    "explanations_figure": (explanations_figure, dict(left=0.1, right=0.98, bottom=0.08, top=0.92)),
}


class FigureRenderer:
    """Renders the report's figures, part of them in a helper process.

    matplotlib spends most of a figure's time laying out ticks and text in Python,
    so two processes render the report's ~25 panels about twice as fast. The helper
    starts with the first figure the cache does not hold (or at ``start()``) and imports
    matplotlib then. ``workers=1`` renders everything in this process. ``cache`` (a
    :class:`~femgran._cache.ResultCache`, settable later): figures drawn before from the same
    inputs are copied from it, and new ones stored in it.
    """

    def __init__(self, workers: int = 2, cache=None):
        self.workers = max(1, int(workers))
        self.cache = cache
        self._pool = None
        self._mine, self._futures, self._load = [], [], [0.0, 0.0]  # load: (this process, helper)
        #: figures copied from the cache, and drawn, since this renderer was made
        self.n_cached = self.n_drawn = 0

    def start(self) -> "FigureRenderer":
        """Start the helper process (``workers`` > 1), which imports matplotlib at once; returns self."""
        if self.workers > 1 and self._pool is None:
            self._pool = cf.ProcessPoolExecutor(max_workers=self.workers - 1, mp_context=mp.get_context("spawn"),
                                                initializer=die_with_parent, initargs=(os.getpid(),))
            self._pool.submit(_warm_up)  # the helper imports matplotlib now
        return self

    def add(self, out: Path, job) -> None:
        """Queue one figure job (file, builder name, args, cost) for ``out``.

        Jobs go, as they come, to whichever process has the lighter load so far: the
        helper starts drawing while this process still writes the tables.
        """
        name, builder, args, cost = job
        key = self._key(builder, args)
        png = self.cache.read(FIGURE_KIND, key, _png_of) if key is not None else None
        if png is not None:
            atomic_write_bytes(out / name, png)
            self.n_cached += 1
            return
        self.start()
        if self._pool is not None and self._load[1] <= self._load[0]:
            self._futures.append((key, self._pool.submit(_render, out / name, builder, args)))
            self._load[1] += cost
        else:
            self._mine.append((out, job, key))
            self._load[0] += cost

    def _key(self, builder: str, args) -> str | None:
        """The cache key of a figure (:func:`femgran._codec.memo_key` of its builder, inputs, matplotlib's version
        and the user's matplotlibrc), or None (no cache, no readable source, inputs that cannot be digested)."""
        if self.cache is None:
            return None
        return memo_key(self.cache, FIGURE_KIND, (builder, args, _mpl_version(), _user_matplotlibrc()))

    def _store(self, key: str | None, png: bytes) -> None:
        self.n_drawn += 1
        if key is not None:
            self.cache.store(FIGURE_KIND, key, {"png": np.frombuffer(png, dtype=np.uint8)}, {})

    def finish(self) -> None:
        """Render this process's share, then wait for the helper's; a failure raises."""
        mine, futs = self._mine, self._futures
        self._mine, self._futures, self._load = [], [], [0.0, 0.0]
        for out, (name, builder, args, _), key in mine:
            self._store(key, _render(out / name, builder, args))
        for key, f in futs:
            self._store(key, f.result())

    def render(self, jobs, out: Path) -> None:
        """Render ``jobs`` [(file, builder name, args, cost)] into ``out``; a failure raises."""
        for j in jobs:
            self.add(out, j)
        self.finish()

    def close(self) -> None:
        """Shut the helper process down (pending jobs cancelled)."""
        if self._pool is not None:
            # killed, not shut down: an orderly exit of the idle helper (its interpreter's teardown) cost the
            # run ~0.15 s, and its jobs are done (finish) or dropped (an error) by now
            kill_workers(self._pool)
            self._pool = None

    def __enter__(self):
        # the helper starts with the first figure that must be drawn (:meth:`add`): a warm run copies every
        # figure from the cache and needs none
        return self

    def __exit__(self, *exc):
        self.close()


def _warm_up() -> None:
    import matplotlib.backends.backend_agg  # noqa: F401
    from matplotlib.figure import Figure

    Figure().savefig(io.BytesIO(), format="png")


def _render(path: Path, builder: str, args) -> bytes:
    """Draw one figure into ``path``; returns the PNG written."""
    fn, margins = BUILDERS[builder]
    fig = fn(*args)
    # fixed margins instead of the constrained-layout engine: it halves the drawing time
    # of these multi-panel figures (the engine lays out every tick label twice)
    fig.set_layout_engine(None)  # None, not "none": the latter keeps refusing subplots_adjust
    fig.subplots_adjust(**margins)
    png = figure_png(fig, dpi=100)
    atomic_write_bytes(path, png)
    return png


def _png_of(arrays: dict, meta: dict) -> bytes:
    """A cached figure's PNG bytes (a uint8 vector that starts as a PNG does)."""
    a = arrays["png"]
    if a.dtype != np.uint8 or a.ndim != 1 or a[:8].tobytes() != _PNG_SIGNATURE:
        raise ValueError("not a PNG")
    return a.tobytes()


def _user_matplotlibrc() -> str:
    """SHA-256 of the matplotlibrc a user's matplotlib would read before its own default (its search order: the
    working folder, ``$MATPLOTLIBRC``, ``$MPLCONFIGDIR`` or ``~/.config/matplotlib``), or "" for none: a style
    of theirs draws other figures. Read without importing matplotlib."""
    import hashlib

    env = os.environ
    candidates = [Path.cwd() / "matplotlibrc"]
    if env.get("MATPLOTLIBRC"):
        rc = Path(env["MATPLOTLIBRC"])
        candidates += [rc, rc / "matplotlibrc"]
    config = Path(env["MPLCONFIGDIR"]) if env.get("MPLCONFIGDIR") else \
        Path(env.get("XDG_CONFIG_HOME") or Path.home() / ".config") / "matplotlib"
    candidates.append(config / "matplotlibrc")
    for c in candidates:
        try:
            if c.is_file():
                return hashlib.sha256(c.read_bytes()).hexdigest()
        except OSError:
            continue
    return ""


def _mpl_version() -> str:
    """matplotlib's version, read without importing it (the warm report may draw nothing)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("matplotlib")
    except PackageNotFoundError:  # pragma: no cover - the report needs matplotlib to draw at all
        return "unknown"
