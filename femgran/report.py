"""The study's report: ``report.md`` with its tables and PNG figures, the CSVs, one provenance JSON.

:func:`write_report` takes a :class:`~femgran.study.StudyResult` and a folder; tables
are written before figures, every file atomically (``femgran run`` also stages the
whole folder, so an interrupted run leaves no half-written output).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ._io import provenance, write_csv, write_json

__all__ = ["write_report", "coupled_rows", "COUPLED_COLUMNS"]

#: Columns of a coupled-dispersion table.
COUPLED_COLUMNS = ["plane", "band", "k_pi_over_a", "f_Hz", "magnet_participation"]


def coupled_rows(disp, participation, planes) -> list:
    """Rows (plane, band, k in pi/a, f [Hz], magnet participation) of a coupled dispersion."""
    rows = []
    for p in planes:
        bp = disp.bands.in_plane(p)
        pp = participation[:, disp.bands.plane_columns(p)]
        for j in range(bp.frequencies.shape[1]):
            for i in range(bp.k.size):
                rows.append((p, j, float(bp.k_pi_over_a[i]), float(bp.frequencies[i, j]), float(pp[i, j])))
    return rows


def _pct(x) -> str:
    return "–" if x is None else f"{100 * x:.2g} %"


def _md_table(header, rows) -> list:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out + [""]


def write_report(result, out: Path, *, total_s: float | None = None, renderer=None) -> list:
    """Write the report of ``result`` into ``out``; returns the file names written.

    Files: ``report.md``, ``provenance.json``, CSVs per item (``stiffness.csv``,
    ``dispersion.csv``, ``magnet_modes.csv``, ``hypothesis.csv``, ``hypothesis_map.csv``,
    ``substrate_table.csv``, ``coupled_<magnet>.csv``, ``complex_bands.csv``,
    ``chain_spectra.csv``) and PNG figures. ``renderer``: a :class:`FigureRenderer`
    (default: render in this process).
    """
    out = Path(out)
    plan, scene = result.plan, result.plan.scene
    items = plan.items
    written = []
    md = [f"# femgran report: {scene.study.name}", ""]
    if scene.study.title:
        md += [f"*{scene.study.title}*", ""]
    md += [f"Scene `{scene.source}`; computed: {', '.join(items)}. "
           f"{plan.n_solves} finite-element solves, {result.reused} reused from the cache"
           + (f"; study time before the report {total_s:.1f} s." if total_s is not None else "."), ""]
    renderer = renderer or FigureRenderer(workers=1)
    figs = []  # (file, builder, args, cost)

    def figure(job):
        """A figure for the report: handed to the renderer now (its helper starts drawing)."""
        figs.append(job)
        renderer.add(out, job)

    def csv(name, header, rows):
        write_csv(out / name, header, rows)
        written.append(name)

    # -- the chain
    s = result.setup
    units = {"K_N": "N/m", "K_S": "N/m", "K_T": "N m", "Kt_N": "N/m", "Kt_S": "N/m", "Kt_T": "N m",
             "f0_Hz": "Hz", "mass_kg": "kg"}
    d = s.as_dict()
    csv("stiffness.csv", ["quantity", "value", "unit"], [(k, float(v), units.get(k, "1")) for k, v in d.items()])
    md += ["## The chain", "",
           f"Beads {scene.beads.diameter_mm:g} mm ({scene.beads.material.name}), F0 = {scene.contacts.F0_N:g} N, "
           f"F = {scene.contacts.F_N:g} N, bead–magnet shear model `{scene.contacts.shear_model}`.", ""]
    md += _md_table(["quantity", "value", "unit"], [(k, f"{v:.4g}", units.get(k, "1")) for k, v in d.items()])

    # -- magnets
    if result.magnets:
        md += ["## Magnets (finite elements)", "",
               "Curved P2 tetrahedra (gmsh + scikit-fem), clamped base unless stated. The error of each "
               f"FEM figure is a two-level Richardson estimate from a solve {scene.mesh.error_factor:g}× coarser "
               "(rate 2, the observed P2 rate of `femgran convergence`).", ""]
        rows, mrows = [], []
        for mr in result.magnets:
            sol = mr.solution
            paper = mr.entry.paper_f_flex1_Hz
            C = sol.compliance.diagonal(sol.compliance.matrix)
            rows.append((mr.name, f"{mr.entry.diameter_mm:g}", f"{mr.entry.height_mm:g}", mr.entry.support,
                         sol.ndof, f"{sol.mesh_size * 1e3:.3g}", f"{sol.f_flex1_Hz:.1f}", _pct(mr.f_flex1_error_rel),
                         "–" if paper is None else f"{paper:g}", f"{C['lateral_m_per_N']:.4g}",
                         f"{C['axial_m_per_N']:.4g}", f"{C['twist_rad_per_Nm']:.4g}"))
            for i, (f, k, p) in enumerate(zip(sol.frequencies, sol.kinds, sol.polarisation)):
                mrows.append((mr.name, i, float(f), k, p))
        md += _md_table(["magnet", "D (mm)", "H (mm)", "support", "DOF", "h (mm)", "f_flex1 FEM (Hz)",
                         "error", "paper (Hz)", "C_lat (m/N)", "C_ax (m/N)", "C_tw (rad/(N m))"], rows)
        for mr in result.magnets:
            paper = mr.entry.paper_f_flex1_Hz
            if paper and abs(mr.solution.f_flex1_Hz / paper - 1) > 0.1:
                md += [f"**{mr.name}**: the FEM f_flex1 is {mr.solution.f_flex1_Hz / paper:.2f} × the paper's "
                       f"{paper:g} Hz, far beyond the discretisation error: the magnet modelled (D = "
                       f"{mr.entry.diameter_mm:g} mm, {mr.entry.support} base) is not the one behind the paper's "
                       "value; its size and support are not given there (a glue layer: `support = \"glue\"`).", ""]
        md += ["Modes up to the cut-off (first listed per magnet in `magnet_modes.csv`):", ""]
        for mr in result.magnets:
            sol = mr.solution
            first = ", ".join(f"{f:.0f} Hz {k}{' ' + p if p else ''}"
                              for f, k, p in list(zip(sol.frequencies, sol.kinds, sol.polarisation))[:8])
            md.append(f"- **{mr.name}**: {first}")
        md.append("")
        csv("magnet_modes.csv", ["magnet", "mode", "f_Hz", "kind", "polarisation"], mrows)
        if "compliance" in items:
            # C(f) by mode acceleration over the scene's range (valid below half the top retained mode)
            lo, hi = scene.study.f_range_Hz
            f = np.concatenate([[0.0], np.linspace(lo, hi, 301)])
            crows = []
            for mr in result.magnets:
                ic = mr.solution.compliance
                for fi, C in zip(f, ic.dynamic(f)):
                    d = ic.diagonal(C)
                    crows.append((mr.name, float(fi), d["lateral_m_per_N"], d["axial_m_per_N"], d["twist_rad_per_Nm"],
                                  ic.valid_below_Hz))
            csv("compliance.csv", ["magnet", "f_Hz", "C_lat_m_per_N", "C_ax_m_per_N", "C_tw_rad_per_Nm",
                                   "valid_below_Hz"], crows)
            md += ["Dynamic compliance C(f) at the contact point (mode acceleration, "
                   + ", ".join(f"{mr.name}: {mr.solution.compliance.omega.size} modes, valid below "
                               f"{mr.solution.compliance.valid_below_Hz / 1e3:.1f} kHz" for mr in result.magnets)
                   + "): `compliance.csv`.", ""]
        if any(mr.entry.diameter_mm == 10.0 for mr in result.magnets):
            md += ["The magnet diameter D = 10 mm is an assumption: the paper does not give it.", ""]

    # -- hypothesis
    hyp = result.hypothesis
    if hyp is not None:
        meas = hyp["measured_gap_edge_Hz"]
        md += ["## Does magnet compliance explain the measured gap?", "",
               f"Measured lower sagittal gap edge: **{meas:g} Hz**. K̃_S fitted to it on a rigid magnet: "
               f"**{hyp['fitted_Kt_S']:.4g} N/m**. K̃_S,eff = (1/K̃_S + C_lat)⁻¹ on the FEM magnet (static); "
               "the gap edge is the minimum of the lowest sagittal band with the effective stiffnesses.", ""]
        rows, crow = [], []
        for mr in result.magnets:
            r = hyp["magnets"][mr.name]
            for model in ("hertz", "rough", "fitted"):
                err = r["gap_edge_error_rel"].get(f"{model}_fem")
                rows.append((mr.name, model, f"{r['Kt_S_contact'][model]:.4g}", f"{r['Kt_S_eff'][model]:.4g}",
                             f"{r['gap_edge_Hz'][f'{model}_rigid']:.0f}", f"{r['gap_edge_Hz'][f'{model}_fem']:.0f}",
                             _pct(err)))
                crow.append((mr.name, model, r["Kt_S_contact"][model], r["Kt_S_eff"][model],
                             r["gap_edge_Hz"][f"{model}_rigid"], r["gap_edge_Hz"][f"{model}_fem"],
                             "" if err is None else err, meas))
        md += _md_table(["magnet", "contact K̃_S", "K̃_S contact (N/m)", "K̃_S,eff (N/m)", "edge, rigid magnet (Hz)",
                         "edge, FEM magnet (Hz)", "FEM error"], rows)
        csv("hypothesis.csv", ["magnet", "contact_model", "Kt_S_contact_N_per_m", "Kt_S_eff_N_per_m",
                               "gap_edge_rigid_Hz", "gap_edge_fem_Hz", "gap_edge_fem_error_rel",
                               "measured_gap_edge_Hz"], crow)
        md += ["### Verdicts", ""]
        for mr in result.magnets:
            r = hyp["magnets"][mr.name]
            md.append(f"- {r['verdict']}")
            if r.get("gap_edge_coupled_Hz") is not None:
                md.append(f"  With the magnet's dynamics (coupled cell, Hertz contact) the lowest sagittal band "
                          f"bottoms out at {r['gap_edge_coupled_Hz']:.0f} Hz (static estimate "
                          f"{r['gap_edge_Hz']['hertz_fem']:.0f} Hz).")
        md.append("")
        names = [mr.name for mr in result.magnets]
        g = {mr.name: hyp["magnets"][mr.name]["gap_edge_Hz"] for mr in result.magnets}
        bars = {"Hertz, rigid": [g[n]["hertz_rigid"] for n in names], "Hertz, FEM": [g[n]["hertz_fem"] for n in names],
                "rough, rigid": [g[n]["rough_rigid"] for n in names], "rough, FEM": [g[n]["rough_fem"] for n in names]}
        errs = [e for mr in result.magnets for e in hyp["magnets"][mr.name]["gap_edge_error_rel"].values()]
        figure(("gap_edges.png", "_gap_edge_figure", (names, bars, meas, max(errs, default=None)), 1))
        md += ["![predicted gap edges](gap_edges.png)", ""]
        mp = hyp["map"]
        mrows = [(float(D), float(H), float(mp["f_flex1_Hz"][i, j]), float(mp["gap_edge_Hz"][i, j]))
                 for i, D in enumerate(mp["D_mm"]) for j, H in enumerate(mp["H_mm"])]
        csv("hypothesis_map.csv", ["D_mm", "H_mm", "f_flex1_Hz", "gap_edge_Hz"], mrows)
        chk = "; ".join(f"at the {n} magnet the map's mesh changes f_flex1 by {_pct(c['f_flex1_diff_rel'])} and the "
                        f"gap edge by {_pct(c['gap_edge_diff_rel'])}" for n, c in mp["checks"].items())
        md += ["### Map over (D, H)", "",
               f"Predicted gap edge (Hertz contact, static, FEM magnet) on a {len(mp['D_mm'])} × {len(mp['H_mm'])} "
               f"grid, meshed {scene.map.mesh_factor:g}× coarser than the default: {chk or 'no check'}. "
               f"White dashed: f_flex1 = {mp['contour_f_flex1_Hz']:g} Hz; red: gap edge = {meas:g} Hz.", "",
               "![map](hypothesis_map.png)", ""]
        figure(("hypothesis_map.png", "_map_figure",
                     (mp, meas, [(m.name, m.entry.diameter_mm, m.entry.height_mm) for m in result.magnets]), 2))

    # -- dispersion
    planes = list(plan.planes)
    if result.dispersion is not None:
        disp = result.dispersion
        rows = []
        for p in planes:
            bp = disp.bands.in_plane(p)
            dom = bp.dominant_dof()
            for j in range(bp.frequencies.shape[1]):
                for i in range(bp.k.size):
                    rows.append((p, j, float(bp.k_pi_over_a[i]), float(bp.frequencies[i, j]),
                                 float(bp.group_velocity[i, j]), bp.dof_labels[dom[i, j]].split(":")[-1]))
        csv("dispersion.csv", ["plane", "band", "k_pi_over_a", "f_Hz", "group_velocity_m_per_s", "dominant_dof"], rows)
        md += ["## Rigid-substrate dispersion", "",
               f"K̃_S = {s.Kt_S:.4g} N/m (η2 = {s.eta2:.3g}).", ""]
        for p in planes:
            gaps = ", ".join(f"[{lo:.0f}, {hi:.0f}]" for lo, hi in disp.gaps[p]) or "none"
            zgv = ", ".join(f"{z.k_pi_over_a:.3f} π/a at {z.f_Hz:.0f} Hz" for z in disp.zgv[p]) or "none"
            md.append(f"- {p}: gaps (Hz) {gaps}; ZGV {zgv}")
        md += ["", "![dispersion](dispersion.png)", ""]
        figure(("dispersion.png", "dispersion_figure", (disp, planes, f"rigid substrate, K̃_S = {s.Kt_S:.3g} N/m"),
                     len(planes)))

    # -- coupled
    if result.coupled:
        md += ["## Coupled dispersion (bead + reduced FEM magnet)", "",
               "Bands coloured by the magnet's share of the kinetic energy; dashed: the magnet's first "
               "flexural frequency.", ""]
        for mr in result.magnets:
            disp, part = result.coupled[mr.name]
            csv(f"coupled_{mr.name}.csv", COUPLED_COLUMNS, coupled_rows(disp, part, planes))
            title = (f"magnet {mr.name}: D {mr.entry.diameter_mm:g} mm, H {mr.entry.height_mm:g} mm, "
                     f"f_flex1 {mr.solution.f_flex1_Hz:.0f} Hz (± {_pct(mr.f_flex1_error_rel)}), "
                     f"{mr.solution.reduced.n_modes} modes")
            figure((f"coupled_{mr.name}.png", "_coupled_figure",
                         (disp, part, planes, mr.solution.f_flex1_Hz, title, 1.05 * scene.study.f_range_Hz[1]),
                         2 * len(planes)))
            f_hi = scene.study.f_range_Hz[1]
            gaps = "; ".join(f"{p} " + (", ".join(f"[{lo:.0f}, {min(hi, f_hi):.0f}{'+' if hi > f_hi else ''}]"
                                                  for lo, hi in disp.gaps[p] if lo < f_hi) or "none")
                             for p in planes)
            w = mr.solution.reduced.omega / (2 * math.pi * 1e3)
            kept = f"{w.size} retained modes, {w.min():.1f}–{w.max():.1f} kHz" if w.size else "no modes"
            md += [f"**{mr.name}** ({kept}; cut-off {plan.f_cutoff_Hz / 1e3:.1f} kHz): gaps below {f_hi / 1e3:g} kHz (Hz; all in "
                   f"`coupled_{mr.name}.csv`'s bands) {gaps}", "", f"![coupled {mr.name}](coupled_{mr.name}.png)", ""]

    # -- complex bands
    if result.complex_bands:
        rows = []
        for name, cb in result.complex_bands.items():
            for fi, kk in zip(cb.f_Hz, cb.k_pi_over_a()):
                rows += [(name, float(fi), float(z.real), float(z.imag)) for z in kk]
        csv("complex_bands.csv", ["substrate", "f_Hz", "re_k_pi_over_a", "im_k_pi_over_a"], rows)
        md += ["## Complex bands k(f)", "",
               "Propagating (black) and evanescent (grey: Re k; red: Im k, attenuation per cell = π Im k(π/a)) "
               "roots, per substrate: rigid magnet and each FEM magnet's dynamic compliance.", "",
               "![complex bands](complex_bands.png)", ""]
        gaps = result.dispersion.gaps_overall if result.dispersion is not None else ()
        errors = {mr.name: mr.f_flex1_error_rel for mr in result.magnets}
        figure(("complex_bands.png", "_complex_figure", (result.complex_bands, gaps, errors),
                     2 * len(result.complex_bands)))

    # -- chains
    if result.spectra:
        ch = scene.chain
        plane = "horizontal" if ch.drive == "z" else "sagittal"
        rows = []
        for name, sps in result.spectra.items():
            for sp in sps:
                for i, fi in enumerate(sp.f_Hz):
                    rows.append((name, sp.n_beads, float(fi), *(float(sp.velocity[a][i]) if a in sp.velocity else ""
                                                                 for a in "xyz")))
        csv("chain_spectra.csv", ["substrate", "beads", "f_Hz", "v_x", "v_y", "v_z"], rows)
        md += ["## Finite chains", "",
               f"{', '.join(map(str, ch.beads))} beads driven along {ch.drive} at bead 1 by a "
               f"{'unit force' if ch.drive_kind == 'force' else 'prescribed unit displacement'} (loss factor "
               f"{ch.loss_factor:g}); velocity of the last bead. The paper's layout: dispersion beside the spectra, "
               "predicted gaps shaded.", ""]
        for name, sps in result.spectra.items():
            if name == "rigid":
                disp = result.dispersion
            else:
                disp = result.coupled.get(name, (None,))[0]
            if disp is None or plane not in disp.gaps:
                continue
            if name == "rigid":
                title = "rigid magnets"
            else:
                mr = next(m for m in result.magnets if m.name == name)
                title = (f"on FEM magnet {name} (f_flex1 {mr.solution.f_flex1_Hz:.0f} Hz "
                         f"± {_pct(mr.f_flex1_error_rel)})")
            figure((f"chain_{name}.png", "paper_layout_figure",
                         (disp, {plane: sps}, title, 1.02 * scene.study.f_range_Hz[1]), 3))
            md += [f"![chain {name}](chain_{name}.png)", ""]

    # -- substrate table
    if result.table is not None:
        cols, rows = result.table
        csv("substrate_table.csv", cols, rows)
        md += ["## Substrate-stiffness table", "",
               f"`substrate_table.csv`: {len(rows)} rows ({', '.join(cols)}).", ""]

    # -- figures last, then the report and provenance
    t = time.perf_counter()
    renderer.finish()
    written += [f[0] for f in figs]
    t_fig = time.perf_counter() - t
    md += ["## Provenance", "", f"femgran, inputs, timings and cache keys: `provenance.json`. "
           f"Timings (s): " + ", ".join(f"{k} {v:.2f}" for k, v in result.timings_s.items()) + f", figures {t_fig:.2f}.", ""]
    from ._io import atomic_write_text

    atomic_write_text(out / "report.md", "\n".join(md))
    written.append("report.md")
    from .study import hypothesis_json

    write_json(out / "provenance.json", provenance(
        "run", {"scene": scene.source, "scene_name": scene.study.name}, dict(result.timings_s, figures=t_fig),
        plan=plan.as_dict(), reused_fem_solves=result.reused, files=sorted(written + ["provenance.json"]),
        hypothesis=hypothesis_json(result)))
    written.append("provenance.json")
    return written


# ----------------------------------------------------------------------------- figures


class FigureRenderer:
    """Renders the report's figures, part of them in a helper process.

    matplotlib spends most of a figure's time laying out ticks and text in Python,
    so two processes render the report's ~25 panels about twice as fast. Create
    it early (``start()``): the helper imports matplotlib while the study runs.
    ``workers=1`` renders everything in this process.
    """

    def __init__(self, workers: int = 2):
        self.workers = max(1, int(workers))
        self._pool = None
        self._mine, self._futures, self._load = [], [], [0.0, 0.0]  # load: (this process, helper)

    def start(self) -> "FigureRenderer":
        if self.workers > 1 and self._pool is None:
            import concurrent.futures as cf
            import multiprocessing as mp

            self._pool = cf.ProcessPoolExecutor(max_workers=self.workers - 1, mp_context=mp.get_context("spawn"))
            self._pool.submit(_warm_up)  # the helper imports matplotlib now
        return self

    def add(self, out: Path, job) -> None:
        """Queue one figure job (file, builder name, args, cost) for ``out``.

        Jobs go, as they come, to whichever process has the lighter load so far: the
        helper starts drawing while this process still writes the tables.
        """
        self.start()
        if self._pool is not None and self._load[1] <= self._load[0]:
            name, builder, args, cost = job
            self._futures.append(self._pool.submit(_render, out / name, builder, args))
            self._load[1] += cost
        else:
            self._mine.append((out, job))
            self._load[0] += job[3]

    def finish(self) -> None:
        """Render this process's share, then wait for the helper's; a failure raises."""
        mine, futs = self._mine, self._futures
        self._mine, self._futures, self._load = [], [], [0.0, 0.0]
        for out, (name, builder, args, _) in mine:
            _render(out / name, builder, args)
        for f in futs:
            f.result()

    def render(self, jobs, out: Path) -> None:
        """Render ``jobs`` [(file, builder name, args, cost)] into ``out``; a failure raises."""
        for j in jobs:
            self.add(out, j)
        self.finish()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()


def _warm_up() -> None:
    import matplotlib.backends.backend_agg  # noqa: F401

    from . import plots  # noqa: F401
    from matplotlib.figure import Figure

    Figure().savefig(__import__("io").BytesIO(), format="png")


def _render(path: Path, builder: str, args) -> None:
    from . import plots
    from .plots import save_figure

    fn = globals().get(builder) or getattr(plots, builder)
    fig = fn(*args)
    # fixed margins instead of the constrained-layout engine: it halves the drawing time
    # of these multi-panel figures (the engine lays out every tick label twice)
    fig.set_layout_engine(None)  # None, not "none": the latter keeps refusing subplots_adjust
    fig.subplots_adjust(**_MARGINS[builder])
    save_figure(fig, path, dpi=100)


#: Figure margins per builder (fractions of the figure), checked by eye on the paper's study.
_MARGINS = {
    "paper_layout_figure": dict(left=0.065, right=0.985, bottom=0.11, top=0.86, wspace=0.22),
    "dispersion_figure": dict(left=0.08, right=0.98, bottom=0.1, top=0.87, wspace=0.25),
    "_coupled_figure": dict(left=0.065, right=0.96, bottom=0.1, top=0.87, wspace=0.45),
    "_complex_figure": dict(left=0.09, right=0.98, bottom=0.05, top=0.97, wspace=0.08, hspace=0.4),
    "_map_figure": dict(left=0.1, right=0.97, bottom=0.1, top=0.93),
    "_gap_edge_figure": dict(left=0.12, right=0.98, bottom=0.08, top=0.91),
}


def _gap_edge_figure(names, bars, measured, fem_error=None):
    from matplotlib.figure import Figure

    from .plots import plot_gap_edges

    fig = Figure(figsize=(6.4, 4), layout="constrained")
    ax = plot_gap_edges(names, bars, fig.add_subplot(), measured_Hz=measured)
    ax.set_title("predicted lower sagittal gap edge (static)"
                 + (f"; FEM discretisation error ≤ {_pct(fem_error)}" if fem_error is not None else ""), fontsize=10)
    return fig


def _map_figure(mp, measured, magnets):
    from matplotlib.figure import Figure

    from .plots import plot_hypothesis_map

    fig = Figure(figsize=(6.8, 5.2))
    ax = plot_hypothesis_map(mp["D_mm"], mp["H_mm"], mp["gap_edge_Hz"], mp["f_flex1_Hz"], fig.add_subplot(),
                             measured_Hz=measured, f_contour_Hz=mp["contour_f_flex1_Hz"], magnets=magnets)
    err = max((c["gap_edge_diff_rel"] for c in mp["checks"].values()), default=None)
    ax.set_title("gap edge over magnet geometry" + (f" (map mesh error ≤ {_pct(err)})" if err is not None else ""),
                 fontsize=10)
    return fig


def _coupled_figure(disp, part, planes, f_flex1_Hz, title, f_max_Hz=None):
    from matplotlib.figure import Figure

    from .plots import plot_participation

    fig = Figure(figsize=(4.6 * len(planes), 5))  # no layout engine: colorbars made under one cannot leave it
    for ax, p in zip(fig.subplots(1, len(planes), squeeze=False)[0], planes):
        plot_participation(disp, p, part, ax, f_magnet_Hz=f_flex1_Hz, f_max_Hz=f_max_Hz)
    fig.suptitle(title, fontsize=10)
    return fig


def _complex_figure(cbs, rigid_gaps, f_flex1_errors=None):
    from matplotlib.figure import Figure

    from .plots import plot_complex_bands

    fig = Figure(figsize=(7.5, 3.6 * len(cbs)), layout="constrained")
    grid = fig.subplots(len(cbs), 2, squeeze=False, sharey=True)
    for row, (name, cb) in zip(grid, cbs.items()):
        plot_complex_bands(cb, row, gaps=rigid_gaps if name == "rigid" else ())
        err = (f_flex1_errors or {}).get(name)
        label = "rigid magnet" if name == "rigid" else f"FEM magnet {name}" + (
            f" (f_flex1 ± {_pct(err)})" if err is not None else "")
        row[0].set_title(f"{label}: Re k", fontsize=9)
        row[1].set_title("Im k", fontsize=9)
    return fig
