"""The joint test (femgran.study.joint): planted truth recovered, the rigid limit, the one stop-band rule, the
measurements' tolerances, and the scene table."""

import math
from dataclasses import replace

import numpy as np
import pytest

from femgran.fem.reduction import ReducedMagnet
from femgran.lattice.features import ExtractorSettings
from femgran.study.explanations import chain_first_resonance_Hz
from femgran.study.joint import (
    FORCE_MODEL_SPREAD,
    ForceGrid,
    JointContext,
    JointMagnets,
    ModelFactory,
    closed_stop_bands,
    fit_lambda_um,
    frequency_tolerances,
    joint_test,
)
from femgran.study.measurements import PAPER_MEASUREMENTS, Measurement
from femgran.study.observables import Observable
from femgran.study.scene import SceneError, default_scene_path, load_scene, parse_scene

EDGE = Observable("edge", "gap_edge", value_Hz=1870.0, beads=(5,))
D_GRID = np.array([6.0, 8.0, 10.0, 12.0, 14.0])
H_GRID = np.array([4.0, 8.0, 16.0, 32.0, 64.0])


def _paper(**joint):
    sc = load_scene(default_scene_path())
    kw = dict(diameters_mm=tuple(D_GRID), heights_mm=(8.0, 16.0, 32.0, 64.0), force_heights_mm=tuple(H_GRID))
    js = replace(sc.joint, **{**kw, **joint})
    return replace(sc, joint=js)


def _forces(D, H):
    """Synthetic array forces with independent D and H dependence (so two measured forces fix both)."""
    F = 10.0 * (D / 10) ** 1.5 * (H / 16) ** 0.3
    F0 = 4.0 * (D / 10) ** 0.5 * (H / 16) ** 1.0
    return F, F0


def _grid(pols=("alternating",)):
    DD, HH = np.meshgrid(D_GRID, H_GRID, indexing="ij")
    F, F0 = _forces(DD, HH)
    n = len(pols)
    sign = np.array([1.0 if p == "alternating" else -1.0 for p in pols])[:, None, None]
    return ForceGrid(tuple(pols), D_GRID, H_GRID, np.stack([F] * n), sign * np.stack([F0] * n),
                     np.full((n,) + F.shape, 1e-3), np.full((n,) + F.shape, 1e-3))


def _ctx(scene, measured=PAPER_MEASUREMENTS):
    hs = scene.hypotheses
    return JointContext(scene.study.f_range_Hz, scene.chain.loss_factor,
                        ExtractorSettings(prominence_dB=hs.prominence_dB, depth_dB=hs.depth_dB), nk=scene.study.nk,
                        measured={m.name: m for m in measured})


def _planted(scene, D, H, lam, drive):
    """The measurements the rough contact on rigid magnets makes at (D, H, λ, drive)."""
    from femgran.study.joint import _zgv_near

    ctx = _ctx(scene)
    F, F0 = _forces(D, H)
    cell = ModelFactory(scene, "rough", F, F0).cell(lam)
    edge = chain_first_resonance_Hz(cell, 5, EDGE, drive, ctx)
    zgv = _zgv_near(cell, ctx, 4570.0)
    gaps = closed_stop_bands(cell, ctx)
    return (Measurement("F", F, "N", 0.01 * F, ""), Measurement("F0", F0, "N", 0.01 * F0, ""),
            Measurement("edge", edge, "Hz", 0.002 * edge, ""), Measurement("dip", zgv, "Hz", 0.002 * zgv, ""),
            Measurement("gaps", float(len(gaps)), "", 0.0, ""), Measurement("short-weaker", 1.0, "", 0.0, ""))


def test_planted_truth_is_recovered_to_two_percent():
    """Measurements made by H2 at known (D, H, λ, drive) between grid points: H2's consistent region holds
    the truth, its best point is within 2 % of D, H and λ, and Hertz on rigid magnets (H0) is refused."""
    truth = dict(D=9.3, H=21.0, lam=3.3, drive="transducer-bead")
    scene = _paper(polarities=("alternating",), fine_points=121, lambda_range_um=(1.0, 5.0))
    meas = _planted(scene, truth["D"], truth["H"], truth["lam"], truth["drive"])
    zero = {k: (0.0, 0.0) for k in FORCE_MODEL_SPREAD}
    res = joint_test(scene, _grid(), None, measurements=meas, force_spread=zero)
    h2 = res.region("H2")
    assert h2.consistent
    assert ("alternating", None, truth["drive"]) in h2.variants
    k = scene.joint.drive_kinds.index(truth["drive"])
    i = int(np.abs(res.D_mm - truth["D"]).argmin())
    j = int(np.abs(np.log(res.H_mm / truth["H"])).argmin())
    assert h2.fields["lam"][0, 0, k, i, j] == pytest.approx(truth["lam"], rel=0.02)
    best = h2.best
    assert best.D_mm == pytest.approx(truth["D"], rel=0.02)
    assert best.H_mm == pytest.approx(truth["H"], rel=0.02)
    # the drive is not identified by these measurements: each drive meets the edge with its own λ, so λ is
    # recovered given the drive (asserted above), and the region's λ range spans the drives'
    lo, hi = h2.lambda_range_um
    assert lo <= truth["lam"] <= hi
    assert not res.region("H0").consistent
    assert "edge" in res.region("H0").best.failing
    assert res.region("H1").judged is False  # no FEM magnets given
    # the loss factor swept at the best point's nearest grid point: at the scene's loss it is the grid's own
    # reading there; a hysteretic loss moves a resonance's peak at second order, so λ barely moves with it
    sweep = {lp.loss_factor / scene.chain.loss_factor: lp for lp in h2.loss_sweep}
    assert sorted(sweep) == pytest.approx([0.5, 1.0, 2.0])
    p, s_, kb = 0, 0, scene.joint.drive_kinds.index(best.drive_kind)
    Dc, Hc = np.array(scene.joint.diameters_mm), np.array(scene.joint.heights_mm)
    D0 = Dc[np.abs(Dc - best.D_mm).argmin()]
    H0 = Hc[np.abs(np.log(Hc / best.H_mm)).argmin()]
    ib, jb = int(np.abs(res.D_mm - D0).argmin()), int(np.abs(res.H_mm - H0).argmin())  # on the fine grid
    nominal = sweep[1.0]
    assert nominal.lambda_um == pytest.approx(h2.fields["lam"][p, s_, kb, ib, jb], rel=1e-7)
    assert nominal.edge_Hz == pytest.approx(h2.fields["edge"][p, s_, kb, ib, jb], rel=1e-7)
    for lp in sweep.values():
        assert lp.lambda_um == pytest.approx(nominal.lambda_um, rel=0.01)
        # a lattice quantity: the loss enters only through the λ the edge needs
        assert lp.zgv_Hz == pytest.approx(nominal.zgv_Hz, rel=1e-3)
    assert not h2.loss_changes_verdict()


def test_forces_that_contradict_the_model_are_said_and_the_rest_still_judged():
    """The same planted truth with a measured F0 no magnet of the grid gives: no hypothesis meets every
    measurement, the sentence says so, and without the forces H2's region still holds the truth."""
    truth = dict(D=9.3, H=21.0, lam=3.3, drive="force")
    scene = _paper(polarities=("alternating",), drive_kinds=("force",), fine_points=61, lambda_range_um=(1.0, 5.0))
    meas = list(_planted(scene, truth["D"], truth["H"], truth["lam"], truth["drive"]))
    meas[1] = Measurement("F0", 40.0, "N", 0.4, "far above every predicted F0")
    zero = {k: (0.0, 0.0) for k in FORCE_MODEL_SPREAD}
    res = joint_test(scene, _grid(), None, measurements=tuple(meas), force_spread=zero)
    h2 = res.region("H2")
    assert not h2.consistent and "F0" in h2.best.failing
    free = h2.without_forces
    assert free.any and free.mask.sum() >= h2.region.sum()
    assert (free.mask | ~h2.region).all()  # dropping measurements only widens the region
    i = int(np.abs(res.D_mm - truth["D"]).argmin())
    j = int(np.abs(np.log(res.H_mm / truth["H"])).argmin())
    assert free.mask[0, 0, 0, i, j]
    assert "without the two measured forces, H2" in res.sentence()
    assert "Without F and F0, H2 meets every other measurement" in h2.summary_without_forces()
    # the finite chains' dip, read beside the lattice's ZGV at three windows on 5 and 15 beads, never judged
    assert [(d.beads, d.window_rel) for d in h2.chain_dips] == [(n, w) for n in (5, 15) for w in (0.10, 0.15, 0.20)]
    assert "dip" not in [c for c in h2.without_forces.best.failing]


def _toy_cantilever(D, H):
    """A reduced magnet of a smooth (D, H) family: first mode 3.4 kHz at 10 x 42.94 mm growing as D / H^2, its
    compliances as 1 / f^2 (a stand-in for the FEM grid, exact at any (D, H))."""
    f = 3400.0 * (D / 10) * (42.94 / H) ** 2
    return _stiff_magnet((3400.0 / f) ** 2)


def test_planted_truth_on_the_fem_path_is_recovered_to_two_percent():
    """H3 (rough contact on compliant magnets) planted at (D, H, λ) between grid points, the magnets of a smooth
    family solved only at the grid points: H3's region holds the truth and its best point is within 2 % of it.

    The truth's magnet resonates near 14 kHz, above the bands it would hybridise with: where a magnet mode
    crosses the chain's bands (H1 near 3.4 kHz) the ZGV appears and vanishes between grid points, and no
    interpolation follows it. The gap count is taken from the nearest grid point, so the truth sits where the
    count does not change between its neighbours (between D = 8 and 10 mm one gap narrows below 2η and is
    dropped: a truth at D = 9.3 mm fails the count by the grid, not by the physics)."""
    from femgran.study.explanations import k0_edge_Hz
    from femgran.study.joint import _zgv_near

    truth = dict(D=10.8, H=20.0, lam=3.3)
    heights = (8.0, 16.0, 24.0, 32.0, 45.0, 64.0)
    scene = _paper(polarities=("alternating",), supports=("clamped",), drive_kinds=("force",), fine_points=121,
                   heights_mm=heights, lambda_range_um=(1.0, 5.0))
    ctx = _ctx(scene)
    F, F0 = _forces(truth["D"], truth["H"])
    cell = ModelFactory(scene, "rough", F, F0, _Sol(_toy_cantilever(truth["D"], truth["H"])), 1e-3).cell(truth["lam"])
    edge = chain_first_resonance_Hz(cell, 5, EDGE, "force", ctx)
    zgv = _zgv_near(cell, ctx, 4570.0)
    Fs, F0s = _forces(truth["D"], 4.0)
    short = ModelFactory(scene, "rough", Fs, F0s, _Sol(_toy_cantilever(truth["D"], 4.0)), 1e-3)
    weaker = k0_edge_Hz(short.cell(truth["lam"])) / short.hertz_rigid_edge_Hz() - 1 < -0.01
    meas = (Measurement("F", F, "N", 0.01 * F, ""), Measurement("F0", F0, "N", 0.01 * F0, ""),
            Measurement("edge", edge, "Hz", 0.002 * edge, ""), Measurement("dip", zgv, "Hz", 0.002 * zgv, ""),
            Measurement("gaps", float(len(closed_stop_bands(cell, ctx))), "", 0.0, ""),
            Measurement("short-weaker", 1.0 if weaker else 0.0, "", 0.0, ""))
    sols = {(D, H, "clamped"): _Sol(_toy_cantilever(D, H)) for D in D_GRID for H in (4.0,) + heights}
    zero = {k: (0.0, 0.0) for k in FORCE_MODEL_SPREAD}
    res = joint_test(scene, _grid(), JointMagnets(sols), measurements=meas, force_spread=zero)
    h3 = res.region("H3")
    assert h3.consistent, h3.summary()
    i = int(np.abs(res.D_mm - truth["D"]).argmin())
    j = int(np.abs(np.log(res.H_mm / truth["H"])).argmin())
    assert h3.region[0, 0, 0, i, j]
    assert h3.fields["lam"][0, 0, 0, i, j] == pytest.approx(truth["lam"], rel=0.02)
    assert h3.best.D_mm == pytest.approx(truth["D"], rel=0.02)
    assert h3.best.H_mm == pytest.approx(truth["H"], rel=0.02)
    assert h3.best.lambda_um == pytest.approx(truth["lam"], rel=0.02)
    # what would tell it from another explanation, predicted over its region (solved at the grid points around
    # it, interpolated between): the truth's own 15-bead edge and spacer edge are inside, the best point's within 2 %
    from femgran.study.joint import _Fine, _over_region

    planted = replace(ctx, measured={m.name: m for m in meas})  # λ is fitted to the planted edge
    on, at_best = _over_region(scene, planted, h3, h3.region, h3.best, _grid(), JointMagnets(sols), D_GRID,
                               np.array(heights), 4.0, _Fine(D_GRID, np.array(heights), res.D_mm, res.H_mm))
    half = ModelFactory(scene, "rough", 0.5 * F, F0, _Sol(_toy_cantilever(truth["D"], truth["H"])), 1e-3)
    want = {"15-bead edge": chain_first_resonance_Hz(cell, 15, replace(EDGE, beads=(15,)), "force", ctx),
            "short-magnet edge": chain_first_resonance_Hz(short.cell(truth["lam"]), 5, EDGE, "force", ctx),
            "edge at F / 2": chain_first_resonance_Hz(half.cell(truth["lam"]), 5, EDGE, "force", ctx)}
    for key, v in want.items():
        assert at_best[key] == pytest.approx(v, rel=0.02), key
        assert np.nanmin(on[key]) * 0.99 <= v <= np.nanmax(on[key]) * 1.01, key


def test_repelling_beads_never_meet_an_attracting_measurement():
    """Equal polarity makes neighbouring beads repel (F0 < 0): no point of it meets the measured F0 = 4 N."""
    scene = _paper(polarities=("alternating", "equal"), drive_kinds=("force",), fine_points=31)
    res = joint_test(scene, _grid(("alternating", "equal")), None)
    assert not res.F0_ok[1].any()
    for reg in res.regions:
        if reg.judged:
            assert not reg.region[1].any()


def _stiff_magnet(scale):
    """A two-mode reduced magnet whose compliances are ``scale`` times a soft one's (scale -> 0: rigid)."""
    w = 2 * math.pi * np.array([3400.0, 9000.0]) / math.sqrt(scale)
    gains = np.array([[0.8, 0.0, 0.0, 0.0], [0.0, 0.0, 0.7, 2.0]])
    resid = scale * np.array([2e-8, 1e-9, 2e-8, 5e-4])
    static = resid + (gains**2 / w[:, None] ** 2).sum(axis=0)
    return ReducedMagnet(w, gains, ("sagittal", "horizontal"), resid, static)


class _Sol:
    def __init__(self, reduced):
        self.reduced = reduced
        self.f_flex1_Hz = float(reduced.omega[0] / (2 * math.pi))


def test_rigid_limit_of_the_fem_hypotheses_is_the_rigid_ones():
    """With magnets a million times stiffer, H1 predicts what H0 does and H3 what H2 does, point by point."""
    scene = _paper(polarities=("alternating",), supports=("clamped",), drive_kinds=("force",), fine_points=21,
                   diameters_mm=(8.0, 10.0, 12.0), heights_mm=(16.0, 32.0, 64.0))
    sols = {(D, H, "clamped"): _Sol(_stiff_magnet(1e-6)) for D in (8.0, 10.0, 12.0) for H in (4.0, 16.0, 32.0, 64.0)}
    res = joint_test(scene, _grid(), JointMagnets(sols))
    for fem, rigid in (("H1", "H0"), ("H3", "H2")):
        a, b = res.region(fem).fields, res.region(rigid).fields
        for key in ("edge", "zgv", "lam"):
            x, y = a[key], b[key]
            both = np.isfinite(x) & np.isfinite(y)
            assert (np.isfinite(x) == np.isfinite(y)).all(), key
            if both.any():
                assert np.max(np.abs(x[both] / y[both] - 1)) < 1e-4, key
        assert (res.region(fem).region == res.region(rigid).region).all()
    # the paper's FEM frequencies are model claims, checked at the best point, never constraints
    claims = {c.name.split(" (")[0]: c for c in res.region("H1").best.claims}
    assert claims["tall f_flex1"].predicted == pytest.approx(3.4e6, rel=1e-9) and not claims["tall f_flex1"].consistent


def test_a_cached_joint_result_is_the_computed_one(tmp_path):
    """The joint test through the cache (femgran._codec.memoized): recorded with its own classes, read back equal,
    computed again when an input changes."""
    from femgran._cache import ResultCache
    from femgran._codec import content_digest, encode, memoized
    from femgran.study.joint import JOINT_RESULT_TYPES, JointResult

    scene = _paper(polarities=("alternating",), drive_kinds=("force",), fine_points=21)
    cache, calls = ResultCache(tmp_path), []

    def compute(grid):
        calls.append(1)
        return joint_test(scene, grid, None)

    a, cached = memoized(cache, "joint-test", (scene, _grid(), None), JOINT_RESULT_TYPES, lambda: compute(_grid()),
                         JointResult)
    assert not cached
    b, cached = memoized(cache, "joint-test", (scene, _grid(), None), JOINT_RESULT_TYPES, lambda: compute(_grid()),
                         JointResult)
    assert cached and len(calls) == 1 and not cache.rejected
    assert content_digest(a) == content_digest(b) and b.sentence() == a.sentence()
    # record for record (types, dtypes and shapes, not only values)
    (ra, ma), (rb, mb) = encode(a, JOINT_RESULT_TYPES), encode(b, JOINT_RESULT_TYPES)
    assert ma == mb and ra.keys() == rb.keys()
    for k in ra:
        assert ra[k].dtype == rb[k].dtype and ra[k].shape == rb[k].shape and ra[k].tobytes() == rb[k].tobytes(), k
    assert [r.region.tolist() for r in b.regions] == [r.region.tolist() for r in a.regions]
    g = _grid()
    moved = ForceGrid(g.polarities, g.D_mm, g.H_mm, g.F_N * 1.01, g.F0_N, g.F_error_rel, g.F0_error_rel)
    _, cached = memoized(cache, "joint-test", (scene, moved, None), JOINT_RESULT_TYPES, lambda: compute(moved))
    assert not cached and len(calls) == 2


def test_one_stop_band_rule_for_rigid_and_coupled_cells():
    """A gap counts only if it closes inside the measured range: the region above a rigid chain's top band and
    a coupled cell's gap that closes above 15 kHz are both left out; the gaps that close below are kept."""
    scene = _paper()
    ctx = _ctx(scene)
    from femgran.coupling import coupled_cell
    from femgran.lattice import paper_setup
    from femgran.lattice.features import lattice_features

    rigid = ModelFactory(scene, "rough", 10.0, 4.0).cell(3.58)
    gaps = closed_stop_bands(rigid, ctx)
    assert len(gaps) == 3 and gaps[0][0] == 0.0  # [0, edge], the ZGV gap, the third (paper: three)
    assert all(hi <= 15000.0 for _, hi in gaps)
    soft = coupled_cell(paper_setup(), _stiff_magnet(1.0), 1e-3)
    every = lattice_features(soft, "sagittal", ctx.nk, min_width_rel=2 * ctx.chain_loss).gaps_Hz
    kept = closed_stop_bands(soft, ctx)
    assert set(kept) == {g for g in every if g[1] <= 15000.0}
    assert any(g[1] > 15000.0 for g in every) or len(kept) == len(every)


def test_lambda_fit_hits_its_target_for_every_drive():
    scene = _paper()
    ctx = _ctx(scene)
    fac = ModelFactory(scene, "rough", 10.0, 4.0)
    for drive in ("force", "displacement", "transducer-bead"):
        lam = fit_lambda_um(fac, 1870.0, drive, ctx)
        assert lam is not None and 0.5 < lam < 20
        assert chain_first_resonance_Hz(fac.cell(lam), 5, EDGE, drive, ctx) == pytest.approx(1870.0, rel=2e-4)
    assert fit_lambda_um(fac, 1e6, "force", ctx) is None  # no λ reaches 1 MHz: said, not extrapolated


def test_tolerances_add_reading_and_input_spreads_in_quadrature():
    scene = _paper()
    tol = frequency_tolerances(scene, _ctx(scene))
    for name in ("edge", "dip"):
        t = tol[name]
        assert t.measurement_rel == pytest.approx(0.01)
        assert t.total_rel == pytest.approx(math.sqrt(0.01**2 + sum(r**2 for _, r in t.inputs)), rel=1e-12)
        assert 0.01 < t.total_rel < 0.05
        assert {w for w, _ in t.inputs} >= {"F ± 0.15 N", "F0 ± 0.15 N", "bead density ± 1 %"}
    # a chain's edge scales as sqrt(K / m): 1 % in the bead's density moves it by 0.5 %
    dens = dict(tol["edge"].inputs)["bead density ± 1 %"]
    assert dens == pytest.approx(0.005, rel=0.05)


def test_force_grid_interpolates_and_refuses_outside():
    g = _grid()
    F, F0, _, _ = g.at("alternating", 10.0, 16.0)
    assert float(F) == pytest.approx(10.0, rel=1e-12) and float(F0) == pytest.approx(4.0, rel=1e-12)
    with pytest.raises(ValueError, match="outside the force grid"):
        g.at("alternating", 20.0, 16.0)


def test_joint_table_is_read_and_checked():
    base = load_scene(default_scene_path())
    assert base.joint.enabled and base.joint.drive_kinds == ("force", "displacement", "transducer-bead")
    text = default_scene_path().read_text()
    bad = text.replace("force_level = 2.0", "force_level = 0.1")
    with pytest.raises(SceneError, match="force_level"):
        parse_scene(bad)
    bad = text.replace('drive_kinds = ["force", "displacement", "transducer-bead"]', 'drive_kinds = ["push"]')
    with pytest.raises(SceneError, match="drive_kinds"):
        parse_scene(bad)
    bad = text.replace("heights_mm = [8.0, 12.0, 16.0, 24.0, 32.0, 45.0, 64.0]", "heights_mm = [64.0, 8.0, 16.0]")
    with pytest.raises(SceneError, match="heights_mm"):
        parse_scene(bad)
    assert not parse_scene(text.split("[joint]")[0]).joint.enabled


def test_a_measurement_separates_only_where_the_regions_ranges_stay_apart():
    """Discriminator: the best points 20 % apart separate at a 1 % tolerance only while the ranges over the two
    regions stay more than 2 % apart; overlapping ranges (one region's range holding the other's value) do not."""
    from femgran.study.joint import Discriminator

    apart = Discriminator("e", "", (("H1", 1000.0), ("H3", 1200.0)), 0.01,
                          (("H1", 990.0, 1010.0, 5, 5), ("H3", 1190.0, 1210.0, 3, 3)))
    assert apart.separation_rel == pytest.approx(180.0 / 1100.0)
    assert apart.separates
    overlap = replace(apart, predicted_range_Hz=(("H1", 900.0, 1250.0, 5, 5), ("H3", 1190.0, 1210.0, 3, 3)))
    assert overlap.separation_rel < 0 and not overlap.separates
    assert replace(apart, predicted_range_Hz=()).separates  # no regions: the best points decide
    assert not replace(apart, predicted_Hz=(("H1", 1000.0), ("H3", 1010.0))).separates
    # a region with points it cannot predict (a jump across a cell) separates nothing: nothing is known there
    unknown = replace(apart, predicted_range_Hz=(("H1", 990.0, 1010.0, 4, 5), ("H3", 1190.0, 1210.0, 3, 3)))
    assert unknown.separation_rel is None and not unknown.separates
    assert not replace(apart, predicted_range_Hz=(("H1", None, None, 0, 5), ("H3", 1190.0, 1210.0, 3, 3))).separates
    # three: every pair must be apart (the narrowest pair, over its own mean, decides)
    three = replace(apart, predicted_Hz=(("H0", 600.0), ("H1", 1000.0), ("H3", 1200.0)),
                    predicted_range_Hz=(("H0", 590.0, 610.0, 2, 2),) + apart.predicted_range_Hz)
    assert three.separation_rel == pytest.approx(180.0 / 1100.0) and three.separates
    close = replace(three, predicted_range_Hz=(("H0", 590.0, 1000.0, 2, 2),) + apart.predicted_range_Hz)
    assert close.separation_rel < 0 and not close.separates
