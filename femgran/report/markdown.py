"""The study's report: ``report.md`` with its tables and PNG figures, the CSVs, one provenance JSON.

:func:`write_report` takes a :class:`~femgran.study.run.StudyResult` and a folder;
each section (chain, magnets, hypothesis, dispersion, coupled, complex bands,
chains, table) adds its Markdown, CSVs and figure jobs; tables are written before
figures, every file atomically (``femgran run`` also stages the whole folder, so
an interrupted run leaves no half-written output).
"""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import numpy as np

from .._io import atomic_write_text, provenance, write_csv, write_json
from ..coupling import axisymmetric_compliance
from .figures import FigureRenderer, percent
from .tables import COUPLED_COLUMNS, DISPERSION_COLUMNS, STIFFNESS_UNITS, coupled_rows, dispersion_rows, stiffness_rows

__all__ = ["write_report", "answer_table", "coupled_rows", "dispersion_rows", "stiffness_rows", "COUPLED_COLUMNS",
           "DISPERSION_COLUMNS", "STIFFNESS_UNITS"]  # the rows re-exported from .tables, their home

def _md_table(header, rows) -> list:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out + [""]


class _Report:
    """What the sections write into: Markdown lines, CSV files, figure jobs."""

    def __init__(self, out: Path, renderer: FigureRenderer):
        self.out, self.renderer = out, renderer
        self.md: list = []
        self.written: list = []
        self.figures: list = []

    def csv(self, name: str, header, rows) -> None:
        write_csv(self.out / name, header, rows)
        self.written.append(name)

    def figure(self, job) -> None:
        """A figure job (file, builder, args, cost), handed to the renderer now (its helper starts drawing)."""
        self.figures.append(job)
        self.renderer.add(self.out, job)


def _num(x, fmt: str) -> str:
    """``fmt`` of a number, "–" for None."""
    return "–" if x is None else fmt.format(x)


def _ranges(D, H, lam) -> str:
    span = lambda r, fmt: f"{r[0]:{fmt}}" if r[0] == r[1] else f"{r[0]:{fmt}}–{r[1]:{fmt}}"
    lam_txt = f", λ {span(lam, '.2g')} µm" if lam else ""
    return f"D {span(D, '.1f')} mm, H {span(H, '.0f')} mm{lam_txt}" + (" (one grid point)" if D[0] == D[1] and
                                                                      H[0] == H[1] else "")


def _failing(point) -> str:
    """The measurements failing at a point, each with the model's value there."""
    parts = []
    for c in point.checks:
        if c.consistent:
            continue
        if c.predicted is None:
            parts.append(f"{c.name} (none)")
        elif c.name in ("gaps", "short-weaker"):
            parts.append(f"{c.name} ({c.predicted:g})")
        else:
            unit = "µm" if c.name == "lambda" else c.unit
            value = f"{c.predicted:.0f}" if unit == "Hz" else f"{c.predicted:.3g}"
            parts.append(f"{c.name} ({value} {unit}".rstrip() + (
                f", {100 * c.residual_rel:+.0f} %)" if c.residual_rel is not None and c.name != "lambda" else ")"))
    return ", ".join(parts) or "nothing"


def answer_table(jt) -> list:
    """The answer's table (Markdown lines): per hypothesis, where it meets every measurement, where every one
    but the two forces, and its closest point with what fails there (the model's values). README.md quotes
    it verbatim (a slow test compares the two)."""
    rows = []
    for reg in jt.regions:
        if not reg.judged:
            rows.append([f"{reg.name} {reg.title}", "not judged", "not judged", reg.note])
            continue
        every = _ranges(reg.D_range_mm, reg.H_range_mm, reg.lambda_range_um) if reg.consistent else "nowhere"
        w = reg.without_forces
        free = _ranges(w.D_range_mm, w.H_range_mm, w.lambda_range_um) if w is not None and w.any else "nowhere"
        b = reg.best
        closest = f"{b.describe()}: " + ("meets every measurement" if reg.consistent else f"fails {_failing(b)}")
        rows.append([f"{reg.name} {reg.title}", every, free, closest])
    return _md_table(["hypothesis", "every measurement", "without F and F0", "closest point"], rows)


def write_report(result, out: Path, *, total_s: float | None = None, renderer=None, run_json: dict | None = None,
                 plan_json: dict | None = None) -> list:
    """Write the report of ``result`` into ``out``; returns the file names written.

    Files: ``report.md``, ``provenance.json``, CSVs per item (``stiffness.csv``,
    ``dispersion.csv``, ``magnet_modes.csv``, ``hypothesis.csv``, ``hypothesis_map.csv``,
    ``substrate_table.csv``, ``coupled_<magnet>.csv``, ``complex_bands.csv``,
    ``chain_spectra.csv``) and PNG figures. ``renderer``: a :class:`FigureRenderer`
    (default: render in this process). ``run_json`` and ``plan_json`` (``femgran run --json`` and
    ``--dry-run --json`` of this run, built by :mod:`femgran.cli.json_output`) go into
    ``provenance.json`` as ``hypothesis`` and ``plan`` when given.
    """
    out = Path(out)
    plan, scene = result.plan, result.plan.scene
    r = _Report(out, renderer or FigureRenderer(workers=1))
    r.md += [f"# femgran report: {scene.study.name}", ""]
    if result.joint is not None:  # the report opens with the answer, in one sentence
        r.md += [f"**Answer.** {result.joint.sentence()}", "", *answer_table(result.joint)]
    if scene.study.title:
        r.md += [f"*{scene.study.title}*", ""]
    r.md += [f"Scene `{scene.source}`; computed: {', '.join(plan.items)}. "
             f"{plan.n_solves} finite-element solves, {result.reused} reused from the cache"
             + (f"; study time before the report {total_s:.1f} s." if total_s is not None else "."), ""]
    head = r.md
    r.md = []
    for section in (_chain, _magnets, _hypothesis, _dispersion, _coupled, _complex, _chains, _table):
        section(r, result)
    # the answer comes first in report.md, written last (its figure jobs follow the others')
    rest, r.md = r.md, []
    _joint(r, result)
    _answer(r, result)
    r.md = head + r.md + rest
    # figures last, then the report and provenance
    t = time.perf_counter()
    r.renderer.finish()
    r.written += [f[0] for f in r.figures]
    t_fig = time.perf_counter() - t
    r.md += ["## Provenance", "", "femgran, inputs, timings and cache keys: `provenance.json`. "
             "Timings (s): " + ", ".join(f"{k} {v:.2f}" for k, v in result.timings_s.items())
             + f", figures {t_fig:.2f} ({r.renderer.n_cached} of {len(r.figures)} copied from the cache).", ""]
    atomic_write_text(out / "report.md", "\n".join(r.md))
    r.written.append("report.md")
    extra = {k: v for k, v in (("plan", plan_json), ("hypothesis", run_json)) if v is not None}
    write_json(out / "provenance.json", provenance(
        "run", {"scene": scene.source, "scene_name": scene.study.name}, dict(result.timings_s, figures=t_fig),
        reused_fem_solves=result.reused, files=sorted(r.written + ["provenance.json"]), **extra))
    r.written.append("provenance.json")
    return r.written


def _cell(c) -> str:
    """One table cell: predicted value, residual, ✓/✗."""
    if c.predicted is None:
        return "not found ✗"
    mark = "✓" if c.consistent else "✗"
    if c.kind == "weaker_than_hertz":
        return f"{100 * c.predicted:+.1f} % vs Hertz {mark}"
    if c.kind == "gap_count":
        res = "" if c.residual_rel is None else f", bounds {100 * c.residual_rel:.1f} %"
        return f"{c.predicted} gaps{res} {mark}"
    return f"{c.predicted:.0f} Hz ({100 * c.residual_rel:+.1f} %) {mark}"


def _in_words(check_name: str) -> str:
    """A check's column header in words: ``dip[5]`` -> ``dip, read on the 5-bead chain``."""
    m = re.fullmatch(r"(.+)\[(\d+)\]", check_name)
    if m:
        return f"{m.group(1)}, read on the {m.group(2)}-bead chain"
    return {"lower-edge": "lower edge (5-bead chain)", "three-gaps": "three gaps (infinite lattice)",
            "short-weaker": "short magnets weaker than Hertz"}.get(check_name, check_name)


def _answer(r: _Report, result) -> None:
    """The first section: which explanation fits what was measured (DESIGN §6)."""
    ex = result.explanations
    if ex is None:
        return
    scene = result.plan.scene
    hs = scene.hypotheses
    title = ("## The single-unknown sweep (the previous test, kept as a diagnostic)" if result.joint is not None
             else "## The answer: which explanation fits everything measured?")
    r.md += [title, "",
             *(["Unlike the joint test above, this sweep holds F at the scene's value, ties the tall magnet's H "
                "to the paper's 3.4 kHz at every D and reads the dip on the finite chains: its verdicts are set "
                "by those choices (issue 21), so they do not answer the question.", ""]
               if result.joint is not None else []),
             "Each hypothesis is fitted to the lower edge alone (read as the measurement was: the first "
             "resonance of the 5-bead spectrum, x drive, x velocity) and judged on every other observable. "
             "The unknowns no fit fixes are swept: the drive (" + ", ".join(hs.drive_kinds) + "), the magnet "
             "support (" + ", ".join(hs.supports) + "), the force and, for H3, D; a hypothesis is consistent "
             "if one combination fits with its parameter in range and every observable within tolerance. "
             "The rows named H1/clamped, H1/glue, H1/bead-bonded and H1/bead-mass are H1 with the magnets "
             "(D, H) at which that convention of the paper's FEM (a bare clamped magnet, a glue layer, the bead "
             "bonded on top, the bead as a point mass) reproduces both its frequencies, 3.4 and 22.7 kHz — no "
             "free parameter left. Each row shows one combination of the unknowns: the first of each list that "
             "fits (for H3 the swept D nearest the scene's).", ""]
    names = []
    for v in ex.verdicts:
        for c in v.nominal.checks:
            if c.name not in names:
                names.append(c.name)
    rows = []
    for v in ex.verdicts:
        nom = v.nominal
        by = {c.name: c for c in nom.checks}
        if v.name.startswith("H1/"):  # D and H fixed by a convention of the paper's FEM
            par = nom.note or "–"
        elif v.parameter_name is None:
            par = "–"
        elif nom.parameter is None:
            par = "no fit"
        else:
            unit = "mm" if v.parameter_name == "D_mm" else "µm"
            lo, hi = v.plausible_range
            par = (f"{'D' if unit == 'mm' else 'λ'} = {nom.parameter:.3g} {unit} "
                   f"({'in' if nom.in_range else 'outside'} {lo:g}–{hi:g})")
        n_ok = len({c.observable for c in nom.checks if c.consistent})
        rows.append([f"**{v.name}** {v.title}", par, nom.variant.describe()]
                    + [_cell(by[n]) if n in by else "–" for n in names]
                    + [f"{n_ok}/{len({c.observable for c in nom.checks})}" if nom.checks else "–",
                       "**yes**" if v.consistent else "no"])
    r.md += _md_table(["hypothesis", "fitted parameter", "combination shown (drive, force, support)"]
                      + [_in_words(n) for n in names]
                      + ["observables met", "consistent under some combination"],
                      rows)
    r.md += ["Verdicts over every variant:", ""]
    r.md += [f"- {v.summary()}" for v in ex.verdicts]
    for v in ex.verdicts:
        spans = sorted({sp for f in v.fits for sp in f.consistent_over})
        if v.parameter_name == "D_mm":
            if spans:
                txt = ", ".join(f"[{a:.2f}, {b:.2f}] mm" for a, b in spans)
                r.md.append(f"- {v.name}: every observable holds for D in {txt} (some variant).")
            else:
                r.md.append(f"- {v.name}: no D in {hs.diameters_mm[0]:g}–{hs.diameters_mm[-1]:g} mm meets every "
                            "observable under any variant.")
    zgv = [(v.name, c) for v in ex.verdicts for c in v.nominal.checks if c.kind == "dip" and c.lattice_Hz]
    if zgv:
        seen = {}
        for name, c in zgv:
            seen.setdefault(name, c)
        r.md.append("- Not judged, for comparison: on the infinite lattice (how the paper compared its dip) "
                    "the ZGV nearest the dip lies at " + ", ".join(
                        f"{c.lattice_Hz:.0f} Hz ({100 * (c.lattice_Hz / c.measured - 1):+.1f} %) for {n}"
                        for n, c in seen.items()) + ".")
    r.md += ["", "Observables (`[[observed]]`; the paper's by default):", ""]
    r.md += [f"- **{o.name}**: {o.describe()}" for o in ex.observables]
    r.md += ["", "Reading the table: a dip read on two chains (`dip[5]`, `dip[15]`) is met if one shows it (the "
             "paper does not say which); the gap count comes from the infinite lattice (gaps narrower than twice "
             "the chain's loss factor dropped), its bound residual leaves out the first gap's top (that is the "
             "lower-edge observable, judged where it was read); \"short-weaker\" is the short magnet's k = 0 edge "
             "against Hertz on a rigid magnet at the same force. Extractor: `femgran.lattice.features`.", ""]
    if ex.showcases:
        edge = next((o.value_Hz for o in ex.observables if o.kind == "gap_edge"), None)
        dip = next((o.value_Hz for o in ex.observables if o.kind == "dip"), None)
        gaps = next((o.bounds_Hz for o in ex.observables if o.kind == "gap_count"), ())
        shows = [(s.label, s.gaps_Hz, s.f_Hz, s.spectra) for s in ex.showcases]
        r.figure(("explanations.png", "explanations_figure", (shows, edge, dip, gaps, scene.study.f_range_Hz), 2))
        r.md += ["![hypotheses against the measured features](explanations.png)", ""]
    # the sweep and the finite-chain bias
    srows = [(s.magnet, f"{s.D_mm:g}", s.support, f"{s.H_mm:.2f}", f"{s.f_flex1_Hz:.1f}",
              "–" if s.calibrated_to_Hz is None else f"{s.calibrated_to_Hz:g}", f"{s.edge_static_Hz:.0f}",
              f"{s.edge_dynamic_Hz:.0f}") for s in ex.sweep]
    r.csv("sweep.csv", ["magnet", "D_mm", "support", "H_mm", "f_flex1_Hz", "calibrated_to_Hz",
                        "edge_static_Hz", "edge_dynamic_Hz"],
          [(s.magnet, s.D_mm, s.support, s.H_mm, s.f_flex1_Hz, s.calibrated_to_Hz or "", s.edge_static_Hz,
            s.edge_dynamic_Hz) for s in ex.sweep])
    r.md += ["### The magnets of the D sweep", "",
             "A magnet with `sweep_height = \"calibrated\"` has its H recalibrated at each D so that its first "
             "flexural mode is at its paper value (the tall one's 3400 Hz is so by construction: it is an input, "
             "not a validation). Edges with Hertz contact at the scene's F: static compliance in series (a "
             "diagnostic) and the dynamic bead + reduced-magnet cell (what H1 uses). `sweep.csv`.", ""]
    r.md += _md_table(["magnet", "D (mm)", "support", "H (mm)", "f_flex1 (Hz)", "calibrated to (Hz)",
                       "edge static (Hz)", "edge dynamic (Hz)"], srows)
    brows = [(b.model, b.n_beads, b.drive_kind, "–" if b.chain_edge_Hz is None else f"{b.chain_edge_Hz:.0f}",
              f"{b.lattice_edge_Hz:.0f}", percent(b.bias_rel)) for b in ex.bias]
    r.md += ["### Finite chain against infinite lattice", "",
             "The same model read two ways: the first resonance of a finite chain and the k = 0 edge of the "
             "infinite lattice. The paper fitted its K̃_S on the lattice; the measurement is a finite chain.", ""]
    r.md += _md_table(["model", "beads", "drive", "chain edge (Hz)", "lattice edge (Hz)", "bias"], brows)
    r.md += [f"Magnet modal loss factor {ex.magnet_loss_factor:g}, chain springs {scene.chain.loss_factor:g}. "
             "η1…η5, p and f0 are defined in `docs/physics.md`.", ""]


def _check_cell(c) -> str:
    """A joint-test check: predicted value, residual, ✓/✗."""
    mark = "✓" if c.consistent else "✗"
    if c.predicted is None:
        return f"none {mark}"
    if c.name == "gaps":
        return f"{c.predicted:.0f} closed gaps {mark}"
    if c.name == "short-weaker":
        return f"{100 * c.predicted:+.1f} % vs Hertz {mark}"
    if c.name == "lambda":
        return f"λ {c.predicted:.3g} µm {mark}"
    if c.unit == "N":
        return f"{c.predicted:.2f} N ({100 * c.residual_rel:+.0f} %) {mark}"
    return f"{c.predicted:.0f} Hz ({100 * c.residual_rel:+.1f} %) {mark}"


def _joint(r: _Report, result) -> None:
    """The answer: the joint test (every measurement, the unknowns searched together)."""
    jt = result.joint
    if jt is None:
        return
    js = jt.settings
    r.md += ["## The joint test: every measurement, the unknowns searched together", "",
             f"Each explanation is judged on what the paper measured, nothing else. The tall magnets' diameter D "
             f"and height H are both free ({js.diameters_mm[0]:g}–{js.diameters_mm[-1]:g} mm and "
             f"{js.heights_mm[0]:g}–{js.heights_mm[-1]:g} mm; the 4 mm magnets share D), and so are the "
             f"magnets' polarity ({', '.join(js.polarities)}), their support ({', '.join(js.supports)}), how the "
             f"transducer drives bead 1 ({', '.join(js.drive_kinds)}; the transducer bead is the bead the paper "
             "glued to its transducer, touching bead 1) and, for rough contact, the elastic length λ, fitted to "
             f"the edge at each point and then held to its plausible range {js.lambda_range_um[0]:g}–"
             f"{js.lambda_range_um[1]:g} µm (`docs/physics.md`). The forces F and F0 come from the array's "
             f"magnetostatics ({js.array_beads} beads on {js.array_beads} magnets, mesh level {js.force_level:g}), "
             "so a magnet size predicts them: they are measurements like the frequencies. A hypothesis's "
             "**consistent region** is where every measurement holds at once, under some polarity, support and "
             f"drive; it is read on a {jt.D_mm.size} x {jt.H_mm.size} grid interpolated linearly in "
             f"(log D, log H) between {len(js.diameters_mm)} x {len(js.heights_mm)} exact solves per variant (every "
             "grid point is a point of it, taken exactly); a grid cell across which the fitted λ jumps from one "
             "branch to another (its λ / F changes by more than 2x) is not judged rather than interpolated.", ""]
    r.md += ["### The measurements and their tolerances", ""]
    rows = []
    for m in jt.measurements:
        t = jt.tolerances.get(m.name)
        if m.name in ("F", "F0"):
            lo, hi = _force_spread(m.name)
            tol = (f"± {m.uncertainty:g} N measured, with the model's mesh error estimate and its spread over the "
                   f"steel's curve, B_r and a coating ({100 * lo:+.0f} % / {100 * hi:+.0f} % for alternating "
                   "polarity)")
        elif t is not None:
            tol = t.describe()
        elif m.name == "gaps":
            tol = "exact count"
        else:
            tol = "edge at least the edge tolerance below Hertz on rigid magnets at the same forces"
        rows.append([m.name, f"{m.value:g} {m.unit}".strip(), m.what, tol])
    r.md += _md_table(["measurement", "value", "what and where", "tolerance"], rows)
    r.md += ["### Each explanation at its best point", "",
             "Inside a consistent region the best point is the most central one (smallest worst residual against "
             "its tolerance); without one, the point failing the fewest measurements. Values there are "
             "interpolated from the grid.", ""]
    names = ["F", "F0", "edge", "dip", "gaps", "short-weaker", "lambda"]
    rows = []
    for reg in jt.regions:
        if not reg.judged:
            rows.append([f"**{reg.name}** {reg.title}", f"not judged: {reg.note}"] + ["–"] * (len(names) + 1))
            continue
        by = {c.name: c for c in reg.best.checks}
        rows.append([f"**{reg.name}** {reg.title}", reg.best.describe()]
                    + [_check_cell(by[n]) if n in by else "–" for n in names]
                    + ["**yes**" if reg.consistent else "no"])
    r.md += _md_table(["explanation", "best point", *names, "consistent somewhere"], rows)
    r.md += [f"- {reg.summary()}" for reg in jt.regions]
    dips = [reg for reg in jt.regions if reg.chain_dips]
    if dips:
        r.md += ["", "Not judged, beside the lattice's ZGV (how the paper compared its dip): the dip read on the finite "
                 "chains at each explanation's closest point, over windows of ±10 % to ±20 % around 4570 Hz (the "
                 "range shown is the reading's spread over the windows). On 5 beads the narrow gap attenuates only "
                 "a few dB and the 15-bead chain has end modes inside it, so a finite chain's minimum need not be "
                 "the ZGV gap:", ""]
        for reg in dips:
            parts = []
            for n in (5, 15):
                v = [d.f_Hz for d in reg.chain_dips if d.beads == n]
                got = [x for x in v if x is not None]
                parts.append(f"{n} beads " + (f"{min(got):.0f}–{max(got):.0f} Hz" if got else "no dip")
                             + (f" ({len(v) - len(got)} window(s) without one)" if got and len(got) < len(v) else ""))
            r.md.append(f"- {reg.name}: " + "; ".join(parts) + ".")
    swept = [reg for reg in jt.regions if reg.loss_sweep]
    if swept:
        r.md += ["", "**The chain's loss factor**, which no measurement fixes, swept at the grid point nearest each "
                 "explanation's closest point (the FEM magnets exist only at grid points, so what fails there can "
                 "differ from the interpolated point of the answer table: the sweep shows whether the loss moves "
                 "it). λ is fitted anew at each loss factor; gaps narrower than twice the loss are not counted:", ""]
        rows = []
        for reg in swept:
            for lp in reg.loss_sweep:
                rows.append([reg.name, f"{lp.loss_factor:.3g}", _num(lp.lambda_um, "{:.3g}"),
                             _num(lp.edge_Hz, "{:.1f}"), _num(lp.zgv_Hz, "{:.1f}"),
                             "–" if lp.n_gaps is None else str(lp.n_gaps), _num(lp.short_drop_rel, "{:+.3f}"),
                             ", ".join(lp.failing) or "none"])
        r.md += _md_table(["explanation", "loss factor", "λ (µm)", "5-bead edge (Hz)", "ZGV (Hz)", "closed gaps",
                           "short magnets vs Hertz", "fails there (of edge, dip, gaps, short, λ)"], rows)
        changed = [reg.name for reg in swept if reg.loss_changes_verdict()]
        r.md.append("")
        r.md.append("The loss factor changes no explanation's verdict at its closest point." if not changed else
                    f"The loss factor changes the verdict of {', '.join(changed)} at its closest point: read its "
                    "region as holding for the scene's loss factor only.")
    r.md += ["", "**The weakest assumption: the forces.** F and F0 enter twice — as measurements, against the array "
             "model, and through the contact stiffnesses. The dynamometer's pull-off force need not be the chain's "
             "static contact force, and the model's forces depend on the steel's curve. The same search with the two "
             "force measurements dropped (the array model's forces still in the contacts):", ""]
    r.md += [f"- {reg.summary_without_forces()}" for reg in jt.regions if reg.summary_without_forces()]
    for reg in jt.regions:
        if reg.lambda_fitted_um:
            lo, hi = reg.lambda_fitted_um
            r.md.append(f"- {reg.name}: the edge fit puts λ in {lo:.3g}–{hi:.3g} µm over the grid; the verdict "
                        f"rests on the plausible range {js.lambda_range_um[0]:g}–{js.lambda_range_um[1]:g} µm.")
    r.md += ["", "### Model claims (the paper's FEM and fitted model), not constraints", ""]
    rows = []
    for reg in jt.regions:
        if reg.judged:
            for c in reg.best.claims:
                rows.append([reg.name, f"{c.name}: {c.measured:g} Hz",
                             "–" if c.predicted is None else f"{c.predicted:.0f} Hz",
                             "–" if c.residual_rel is None else f"{100 * c.residual_rel:.1f} %",
                             "agrees" if c.consistent else "differs"])
    r.md += _md_table(["explanation", "the paper's claim (its fitted model's gap, upper bound; its FEM's "
                       "frequency)", "this model there (nearest closed gap's upper bound; the grid magnet's "
                       "f_flex1)", "worst difference", "within 3 %"], rows)
    if jt.discriminators:
        r.md += ["### What would tell them apart", "",
                 "Predicted by each explanation, for measurements the paper did not make, at its best point and, in "
                 "brackets, over its whole region (every fine point of it, in D, H, polarity, support and drive; "
                 "solved exactly at the grid points around the region and interpolated between them as the edge "
                 "is; not across a cell where it jumps): a prediction is only as sharp as the region is small. A "
                 "measurement separates the explanations when every two best points differ by more than twice the "
                 "edge tolerance and every two ranges stay that far apart, every point of the regions predicted "
                 "(the gap between the ranges, over their mean):",
                 ""]
        hyps = [n for n, _ in jt.discriminators[0].predicted_Hz]

        def cell(d, h, v):
            rng = next((x[1:] for x in d.predicted_range_Hz if x[0] == h), None)
            text = "–" if v is None else f"{v:.0f} Hz"
            if rng is None:
                return text
            lo, hi, n, total = rng
            if lo is None:
                return f"{text} [no point of its {total} predicted]"
            over = f"{total} point{'s' if total != 1 else ''}" if n == total else f"{n} of its {total} points"
            return f"{text} [{lo:.0f}–{hi:.0f} over {over}]"

        rows = [[d.what] + [cell(d, h, v) for h, v in d.predicted_Hz]
                + ["–" if d.spread_rel is None else f"{100 * d.spread_rel:.0f} %",
                   "–" if d.separation_rel is None else ("they overlap" if d.separation_rel <= 0
                                                          else f"{100 * d.separation_rel:.0f} %"),
                   "yes" if d.separates else "no"] for d in jt.discriminators]
        r.md += _md_table(["measurement", *hyps, "spread", "gap between the ranges", f"separates (> 2 x the edge "
                           f"tolerance {100 * jt.tolerances['edge'].total_rel:.1f} %)"], rows)
    bands = []
    for p in range(len(jt.polarities)):
        per = {}
        for reg in jt.regions:
            if reg.judged:
                rough = "lambda" in reg.ok
                per[reg.name] = {
                    "fit": reg.ok["lambda" if rough else "edge"][p].any(axis=(0, 1)),
                    "fit_label": "λ in its plausible range" if rough else "edge",
                    "dip": reg.ok["dip"][p].any(axis=(0, 1)), "region": reg.region[p].any(axis=(0, 1)),
                    "free": reg.without_forces.mask[p].any(axis=(0, 1)),
                    "what": ("meets every measurement (filled)" if reg.consistent else
                             "meets all but the forces (hatched)" if reg.without_forces.any else
                             "meets them nowhere")}
        bands.append(per)
    r.figure(("joint_map.png", "joint_map_figure", (jt.D_mm, jt.H_mm, jt.polarities, jt.F_N, jt.F0_N, jt.F_ok,
                                                     jt.F0_ok, bands), 2))
    r.md += ["![the joint test's (D, H) map](joint_map.png)", "",
             "The map: where F and F0 meet their measurements (shaded, with the model's line at the measured level); "
             "for each explanation where it meets the edge (Hertz contact) or has its fitted λ in the plausible "
             "range (rough contact; it meets the edge by construction) — dashed — and the dip — dotted —, where it "
             "meets every measurement (filled) and every one but the forces (hatched); for each polarity, any "
             "support and drive.", ""]
    r.csv("joint.csv", ["hypothesis", "consistent", "D_min_mm", "D_max_mm", "H_min_mm", "H_max_mm",
                        "lambda_min_um", "lambda_max_um", "best_point", "failing_at_best"],
          [(reg.name, reg.consistent, *(reg.D_range_mm or ("", "")), *(reg.H_range_mm or ("", "")),
            *(reg.lambda_range_um or ("", "")), reg.best.describe() if reg.best else "",
            " ".join(reg.best.failing) if reg.best else "") for reg in jt.regions])


def _force_spread(name: str) -> tuple:
    from ..study.joint import FORCE_MODEL_SPREAD

    return FORCE_MODEL_SPREAD[(name, "alternating")]


def _chain(r: _Report, result) -> None:
    scene, s = result.plan.scene, result.setup
    rows = stiffness_rows(s)
    r.csv("stiffness.csv", ["quantity", "value", "unit"], rows)
    r.md += ["## The chain", "",
             f"Beads {scene.beads.diameter_mm:g} mm ({scene.beads.material.name}), F0 = {scene.contacts.F0_N:g} N, "
             f"F = {scene.contacts.F_N:g} N, bead–magnet shear model `{scene.contacts.shear_model}`.", ""]
    r.md += _md_table(["quantity", "value", "unit"], [(k, f"{v:.4g}", u) for k, v, u in rows])
    r.md += ["η1 … η5 are the paper's stiffness ratios η1 = K_N/K_S, η2 = K̃_S/K_S, η3 = K̃_N/K_S, "
             "η4 = K_T/(K_S R²), η5 = K̃_T/(K_S R²) (K bead–bead, K̃ bead–magnet; N normal, S shear, T twist), "
             "p = m R²/I and f0 = √(K_S/m)/2π (`docs/physics.md`).", ""]


def _magnets(r: _Report, result) -> None:
    if not result.magnets:
        return
    scene = result.plan.scene
    r.md += ["## Magnets (finite elements)", "",
             "Curved P2 tetrahedra (gmsh + scikit-fem), clamped base unless stated. The error of each "
             f"FEM figure is a two-level Richardson estimate from a solve {scene.mesh.error_factor:g}× coarser "
             "(rate 2, the observed P2 rate of `femgran convergence`).", ""]
    rows, mrows = [], []
    for mr in result.magnets:
        sol, paper_f = mr.solution, mr.entry.paper_f_flex1_Hz
        lat, ax, tw = axisymmetric_compliance(sol.compliance.matrix)
        rows.append((mr.name, f"{mr.entry.diameter_mm:g}", f"{mr.entry.height_mm:g}", mr.entry.support,
                     sol.ndof, f"{sol.mesh_size * 1e3:.3g}", f"{sol.f_flex1_Hz:.1f}", percent(mr.f_flex1_error_rel),
                     "–" if paper_f is None else f"{paper_f:g}", f"{lat:.4g}", f"{ax:.4g}", f"{tw:.4g}"))
        mrows += [(mr.name, i, float(f), k, p)
                  for i, (f, k, p) in enumerate(zip(sol.frequencies, sol.kinds, sol.polarisation))]
    r.md += _md_table(["magnet", "D (mm)", "H (mm)", "support", "DOF", "h (mm)", "f_flex1 FEM (Hz)",
                       "error", "paper (Hz)", "C_lat (m/N)", "C_ax (m/N)", "C_tw (rad/(N m))"], rows)
    calibrated = [mr.name for mr in result.magnets if mr.entry.sweep_height == "calibrated"]
    if calibrated:
        r.md += [f"The height of {', '.join(calibrated)} was calibrated so that its first flexural mode is at the "
                 "paper's value: the agreement of those two columns is by construction, not a validation.", ""]
    for mr in result.magnets:
        paper_f = mr.entry.paper_f_flex1_Hz
        if paper_f and abs(mr.solution.f_flex1_Hz / paper_f - 1) > 0.1:
            r.md += [f"**{mr.name}**: the FEM f_flex1 is {mr.solution.f_flex1_Hz / paper_f:.2f} × the paper's "
                     f"{paper_f:g} Hz, far beyond the discretisation error: the magnet modelled (D = "
                     f"{mr.entry.diameter_mm:g} mm, {mr.entry.support} base) is not the one behind the paper's "
                     "value; its size and support are not given there (a glue layer: `support = \"glue\"`).", ""]
    r.md += ["Modes up to the cut-off (first listed per magnet in `magnet_modes.csv`):", ""]
    for mr in result.magnets:
        sol = mr.solution
        first = ", ".join(f"{f:.0f} Hz {k}{' ' + p if p else ''}"
                          for f, k, p in list(zip(sol.frequencies, sol.kinds, sol.polarisation))[:8])
        r.md.append(f"- **{mr.name}**: {first}")
    r.md.append("")
    r.csv("magnet_modes.csv", ["magnet", "mode", "f_Hz", "kind", "polarisation"], mrows)
    if "compliance" in result.plan.items:
        _compliance(r, result)
    if any(mr.entry.diameter_mm == 10.0 for mr in result.magnets):
        r.md += ["The magnet diameter D = 10 mm is an assumption: the paper does not give it.", ""]


def _compliance(r: _Report, result) -> None:
    # C(f) by mode acceleration over the scene's range (valid below half the top retained mode)
    lo, hi = result.plan.scene.study.f_range_Hz
    f = np.concatenate([[0.0], np.linspace(lo, hi, 301)])
    rows = []
    for mr in result.magnets:
        ic = mr.solution.compliance
        lat, ax, tw = axisymmetric_compliance(ic.dynamic(f))
        rows += [(mr.name, float(fi), float(a), float(b), float(c), ic.valid_below_Hz)
                 for fi, a, b, c in zip(f, lat, ax, tw)]
    r.csv("compliance.csv", ["magnet", "f_Hz", "C_lat_m_per_N", "C_ax_m_per_N", "C_tw_rad_per_Nm",
                             "valid_below_Hz"], rows)
    r.md += ["Dynamic compliance C(f) at the contact point (mode acceleration, "
             + ", ".join(f"{mr.name}: {mr.solution.compliance.omega.size} modes, valid below "
                         f"{mr.solution.compliance.valid_below_Hz / 1e3:.1f} kHz" for mr in result.magnets)
             + "): `compliance.csv`.", ""]


def _hypothesis(r: _Report, result) -> None:
    hyp = result.hypothesis
    if hyp is None:
        return
    scene, meas = result.plan.scene, hyp.measured_gap_edge_Hz
    r.md += ["## Per magnet at the assumed D: the static diagnostic and the dynamic edge", "",
             f"Measured lower sagittal gap edge: **{meas:g} Hz**. K̃_S fitted to it on a rigid magnet (on the "
             f"infinite lattice, as the paper did): **{hyp.fitted_Kt_S:.4g} N/m**. K̃_S,eff = (1/K̃_S + C_lat)⁻¹ "
             "on the FEM magnet (static compliance in series: a diagnostic only, the edge lies near f_flex1 / 2 "
             "where the magnet's compliance is amplified); the gap edge is the minimum of the lowest sagittal "
             "band with the effective stiffnesses. The verdicts below use the dynamic edge (bead + reduced "
             "magnet), at the scene's D; the answer above sweeps D.", ""]
    rows, crow = [], []
    for m in hyp.magnets:
        for c in m.contacts:
            rows.append((m.name, c.model, f"{c.Kt_S_contact:.4g}", f"{c.Kt_S_eff:.4g}", f"{c.edge_rigid_Hz:.0f}",
                         f"{c.edge_fem_Hz:.0f}", percent(c.edge_fem_error_rel)))
            crow.append((m.name, c.model, c.Kt_S_contact, c.Kt_S_eff, c.edge_rigid_Hz, c.edge_fem_Hz,
                         "" if c.edge_fem_error_rel is None else c.edge_fem_error_rel, meas))
    r.md += _md_table(["magnet", "contact K̃_S", "K̃_S contact (N/m)", "K̃_S,eff (N/m)", "edge, rigid magnet (Hz)",
                       "edge, FEM magnet (Hz)", "FEM error"], rows)
    r.csv("hypothesis.csv", ["magnet", "contact_model", "Kt_S_contact_N_per_m", "Kt_S_eff_N_per_m",
                             "gap_edge_rigid_Hz", "gap_edge_fem_Hz", "gap_edge_fem_error_rel",
                             "measured_gap_edge_Hz"], crow)
    r.md += ["### Verdicts", ""]
    for m in hyp.magnets:
        r.md.append(f"- {m.verdict}")
        if m.gap_edge_coupled_Hz is not None:
            r.md.append(f"  With the magnet's dynamics (coupled cell, Hertz contact) the lowest sagittal band "
                        f"bottoms out at {m.gap_edge_coupled_Hz:.0f} Hz (static estimate "
                        f"{m.contact('hertz').edge_fem_Hz:.0f} Hz).")
    r.md.append("")
    names = [m.name for m in hyp.magnets]
    # what the verdict uses first (the dynamic edge of the coupled cell), the static FEM bars marked as the
    # diagnostics they are (at the edge the magnet's compliance is amplified by its resonance)
    nan = float("nan")
    bars = {"Hertz, rigid magnet": [m.contact("hertz").edge_rigid_Hz for m in hyp.magnets],
            "Hertz, FEM magnet, dynamic (verdict)": [nan if m.gap_edge_coupled_Hz is None else m.gap_edge_coupled_Hz
                                                     for m in hyp.magnets],
            "Hertz, FEM magnet, static (diagnostic)": [m.contact("hertz").edge_fem_Hz for m in hyp.magnets],
            "rough, rigid magnet": [m.contact("rough").edge_rigid_Hz for m in hyp.magnets],
            "rough, FEM magnet, static (diagnostic)": [m.contact("rough").edge_fem_Hz for m in hyp.magnets]}
    errs = [c.edge_fem_error_rel for m in hyp.magnets for c in m.contacts if c.edge_fem_error_rel is not None]
    r.figure(("gap_edges.png", "gap_edge_figure", (names, bars, meas, max(errs, default=None)), 1))
    r.md += ["![predicted gap edges](gap_edges.png)", "",
             "The verdict uses the dynamic edge; the hatched static bars are diagnostics only.", ""]
    mp = hyp.map
    if mp is None:
        _forces(r, hyp)
        return
    r.csv("hypothesis_map.csv", ["D_mm", "H_mm", "f_flex1_Hz", "gap_edge_Hz"],
          [(float(D), float(H), float(mp.f_flex1_Hz[i, j]), float(mp.gap_edge_Hz[i, j]))
           for i, D in enumerate(mp.D_mm) for j, H in enumerate(mp.H_mm)])
    chk = "; ".join(f"at the {n} magnet the map's mesh changes f_flex1 by {percent(c.f_flex1_diff_rel)} and the "
                    f"gap edge by {percent(c.gap_edge_diff_rel)}" for n, c in mp.checks.items())
    r.md += ["### Map over (D, H)", "",
             f"Predicted gap edge (Hertz contact, static, FEM magnet) on a {len(mp.D_mm)} × {len(mp.H_mm)} "
             f"grid, meshed {scene.map.mesh_factor:g}× coarser than the default: {chk or 'no check'}. "
             f"White dashed: f_flex1 = {mp.contour_f_flex1_Hz:g} Hz; red: gap edge = {meas:g} Hz.", "",
             "![map](hypothesis_map.png)", ""]
    r.figure(("hypothesis_map.png", "map_figure",
              (mp, meas, [(m.name, m.entry.diameter_mm, m.entry.height_mm) for m in result.magnets]), 2))
    _forces(r, hyp)


def _forces(r: _Report, hyp) -> None:
    """The magnets' computed pull on the bead against the force used, and the size both paper numbers imply."""
    rows = [(m.name, f"{m.F_N:g}", "–" if m.F_magnetic_N is None else f"{m.F_magnetic_N:.3f}",
             percent(m.F_magnetic_error_rel)) for m in hyp.magnets]
    if all(m.F_magnetic_N is None for m in hyp.magnets):
        return
    r.md += ["### The magnet's pull on its bead", "",
             "Magnetostatics (axisymmetric FEM, B_r of the scene, a saturating 440C bead touching the top face; "
             "docs/validation.md): the force each magnet puts on its bead, beside the force the contact "
             "stiffnesses above use (`[[magnets]] F_N = \"magnetic\"` makes the study use the computed one).", ""]
    r.md += _md_table(["magnet", "F used (N)", "pull computed (N)", "error"], rows)
    pm = hyp.paper_magnet
    if pm is None or pm.D_mm.size == 0:
        return
    where = (f"D = {pm.D_at_target_mm:.2f} mm, H = {pm.H_at_target_mm:.2f} mm" if pm.D_at_target_mm is not None
             else f"no swept D: along the contour F runs from {pm.F_N.min():.1f} N (D = {pm.D_mm.min():g} mm) "
                  f"to {pm.F_N.max():.1f} N (D = {pm.D_mm.max():g} mm)")
    along = "the map's contour" if hyp.map is not None else "the contour (the D sweep's calibrated magnets)"
    r.md += [f"Along {along} f_flex1 = {pm.f_target_Hz:g} Hz, the magnet that also pulls with the paper's "
             f"F = {pm.F_target_N:g} N: {where} (forces on a 2x coarser mesh).", ""]


def _dispersion(r: _Report, result) -> None:
    disp = result.dispersion
    if disp is None:
        return
    planes, s = list(result.plan.planes), result.setup
    r.csv("dispersion.csv", DISPERSION_COLUMNS, dispersion_rows(disp, planes))
    r.md += ["## Rigid-substrate dispersion", "", f"K̃_S = {s.Kt_S:.4g} N/m (η2 = {s.eta2:.3g}).", ""]
    for p in planes:
        gaps = ", ".join(f"[{lo:.0f}, {hi:.0f}]" for lo, hi in disp.gaps[p]) or "none"
        zgv = ", ".join(f"{z.k_pi_over_a:.3f} π/a at {z.f_Hz:.0f} Hz" for z in disp.zgv[p]) or "none"
        top = float(disp.bands.in_plane(p).frequencies.max())
        r.md.append(f"- {p}: gaps (Hz) {gaps}, and above the top band from {top:.0f} Hz (no wave propagates "
                    f"there); ZGV {zgv}")
    r.md += ["", "![dispersion](dispersion.png)", ""]
    r.figure(("dispersion.png", "dispersion_figure", (disp, planes, f"rigid substrate, K̃_S = {s.Kt_S:.3g} N/m"),
              len(planes)))


def _coupled(r: _Report, result) -> None:
    if not result.coupled:
        return
    plan, scene = result.plan, result.plan.scene
    planes, f_hi = list(plan.planes), scene.study.f_range_Hz[1]
    r.md += ["## Coupled dispersion (bead + reduced FEM magnet)", "",
             "Bands coloured by the magnet's share of the kinetic energy; dashed: the magnet's first "
             "flexural frequency.", ""]
    for mr in result.magnets:
        c = result.coupled[mr.name]
        disp = c.dispersion
        r.csv(f"coupled_{mr.name}.csv", COUPLED_COLUMNS, coupled_rows(disp, c.participation, planes))
        title = (f"magnet {mr.name}: D {mr.entry.diameter_mm:g} mm, H {mr.entry.height_mm:g} mm, "
                 f"f_flex1 {mr.solution.f_flex1_Hz:.0f} Hz (± {percent(mr.f_flex1_error_rel)}), "
                 f"{mr.solution.reduced.n_modes} modes")
        r.figure((f"coupled_{mr.name}.png", "coupled_figure",
                  (disp, c.participation, planes, mr.solution.f_flex1_Hz, title, 1.05 * f_hi), 2 * len(planes)))
        gaps = "; ".join(f"{p} " + (", ".join(f"[{lo:.0f}, {min(hi, f_hi):.0f}{'+' if hi > f_hi else ''}]"
                                              for lo, hi in disp.gaps[p] if lo < f_hi) or "none")
                         for p in planes)
        w = mr.solution.reduced.omega / (2 * math.pi * 1e3)
        kept = f"{w.size} retained modes, {w.min():.1f}–{w.max():.1f} kHz" if w.size else "no modes"
        r.md += [f"**{mr.name}** ({kept}; cut-off {plan.f_cutoff_Hz / 1e3:.1f} kHz): gaps below {f_hi / 1e3:g} kHz "
                 f"(Hz; all in `coupled_{mr.name}.csv`'s bands) {gaps}", "",
                 f"![coupled {mr.name}](coupled_{mr.name}.png)", ""]


def _complex(r: _Report, result) -> None:
    if not result.complex_bands_by_plane:
        return
    rows = []
    for name, by_plane in result.complex_bands_by_plane.items():
        for plane, cb in by_plane.items():
            for fi, kk in zip(cb.f_Hz, cb.k_pi_over_a()):
                rows += [(name, float(fi), float(z.real), float(z.imag), plane) for z in kk]
    r.csv("complex_bands.csv", ["substrate", "f_Hz", "re_k_pi_over_a", "im_k_pi_over_a", "plane"], rows)
    r.md += ["## Complex bands k(f)", "",
             "Per substrate (rigid magnet, each FEM magnet's dynamic compliance) and plane: propagating roots "
             "(dark: sagittal black, horizontal blue) and evanescent ones (light: Re k; Im k on the right, "
             "attenuation per cell = π Im k(π/a)). Shaded: each plane's gaps of that substrate's band structure "
             "(grey sagittal, blue horizontal).", "",
             "![complex bands](complex_bands.png)", ""]
    gaps = {}
    if result.dispersion is not None:
        gaps["rigid"] = result.dispersion.gaps
    for name, c in result.coupled.items():
        gaps[name] = c.dispersion.gaps
    errors = {mr.name: mr.f_flex1_error_rel for mr in result.magnets}
    r.figure(("complex_bands.png", "complex_figure", (result.complex_bands_by_plane, gaps, errors),
              2 * len(result.complex_bands_by_plane)))


def _chains(r: _Report, result) -> None:
    if not result.spectra:
        return
    scene = result.plan.scene
    ch = scene.chain
    plane = "horizontal" if ch.drive == "z" else "sagittal"
    rows = []
    for name, sps in result.spectra.items():
        for sp in sps:
            for i, fi in enumerate(sp.f_Hz):
                rows.append((name, sp.n_beads, float(fi), *(float(sp.velocity[a][i]) if a in sp.velocity else ""
                                                             for a in "xyz")))
    r.csv("chain_spectra.csv", ["substrate", "beads", "f_Hz", "v_x", "v_y", "v_z"], rows)
    r.md += ["## Finite chains", "",
             f"{', '.join(map(str, ch.beads))} beads driven along {ch.drive} at bead 1 by a "
             f"{'unit force' if ch.drive_kind == 'force' else 'prescribed unit displacement'} (loss factor "
             f"{ch.loss_factor:g}); velocity of the last bead. The paper's layout: dispersion beside the spectra, "
             "predicted gaps shaded.", ""]
    for name, sps in result.spectra.items():
        if name == "rigid":
            disp, title = result.dispersion, "rigid magnets"
        else:
            c = result.coupled.get(name)
            disp = c.dispersion if c is not None else None
            mr = result.magnet(name)
            title = f"on FEM magnet {name} (f_flex1 {mr.solution.f_flex1_Hz:.0f} Hz ± {percent(mr.f_flex1_error_rel)})"
        if disp is None or plane not in disp.gaps:
            continue
        r.figure((f"chain_{name}.png", "paper_layout_figure",
                  (disp, {plane: sps}, title, 1.02 * scene.study.f_range_Hz[1]), 3))
        r.md += [f"![chain {name}](chain_{name}.png)", ""]


def _table(r: _Report, result) -> None:
    if result.table is None:
        return
    cols, rows = result.table.columns, result.table.rows
    r.csv("substrate_table.csv", cols, rows)
    r.md += ["## Substrate-stiffness table", "", f"`substrate_table.csv`: {len(rows)} rows ({', '.join(cols)}).", ""]
