"""`femgran run` with finite elements: the report, cache reuse, interruption, the paper's study."""

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from _support import FEM_RTOL

from femgran.cli import main
from femgran.study.scene import scenes_dir

pytestmark = pytest.mark.gmsh

SMALL = """\
[study]
name = "small"
compute = ["magnet-modes", "compliance", "coupled-dispersion", "chain-spectrum"]
planes = ["sagittal"]
f_range_Hz = [100.0, 5000.0]
n_frequencies = 200
nk = 41

[beads]
diameter_mm = 15.875

[contacts]
F0_N = 4.0
F_N = 10.0

[[magnets]]
name = "tall"
diameter_mm = 10.0
height_mm = 42.94
paper_f_flex1_Hz = 3400.0

[chain]
beads = [5]
"""


def _png_ok(path: Path) -> bool:
    from PIL import Image

    im = Image.open(path).convert("L")
    lo, hi = im.getextrema()
    return im.size[0] > 300 and hi - lo > 100  # not blank


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("FEMGRAN_CACHE_DIR", str(d))
    return d


def _run(argv, capsys):
    t = time.perf_counter()
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 0, err
    return out, err, time.perf_counter() - t


def test_small_fem_scene_then_cache_reuse(tmp_path, cache, capsys):
    scene = tmp_path / "small.toml"
    scene.write_text(SMALL)
    out = tmp_path / "out"
    text, err, cold = _run(["run", str(scene), "--out", str(out), "--workers", "1"], capsys)
    assert text.strip().splitlines()[-1] == f"report: {out / 'report.md'}"
    assert "2 to compute" in err  # the magnet and its coarser twin for the error estimate
    files = {p.name for p in out.iterdir()}
    assert {"report.md", "provenance.json", "magnet_modes.csv", "coupled_tall.csv", "coupled_tall.png",
            "chain_spectra.csv", "chain_tall.png", "chain_rigid.png", "stiffness.csv"} <= files
    assert _png_ok(out / "coupled_tall.png") and _png_ok(out / "chain_tall.png")
    report = (out / "report.md").read_text()
    assert "| tall | 10 | 42.94 |" in report and "![coupled tall](coupled_tall.png)" in report
    # modes only up to the cut-off the range needs: 2.5 x max(5 kHz, the rigid chain's top band)
    prov = json.loads((out / "provenance.json").read_text())
    cutoff = prov["plan"]["f_cutoff_Hz"]
    assert 2.5 * 5000 <= cutoff < 2.5 * 16000
    # the second run: the plan says everything is reused, and it is much faster
    text, _, _ = _run(["run", str(scene), "--dry-run"], capsys)
    assert "2 reused from the cache, 0 to compute" in text and text.count("reuse ") == 2
    _, err, warm = _run(["run", str(scene), "--out", str(tmp_path / "out2"), "--workers", "1"], capsys)
    assert "0 of 2 solves to compute" in err
    assert warm < 0.6 * cold
    # the cache lives in the user cache folder, not the output folder
    entries = sorted((cache / "results" / "magnet-solution").glob("*.npz"))
    assert len(entries) == 2 and not list(out.glob("*.npz"))
    # entries are numbers only: they load without pickle
    for e in entries:
        with np.load(e, allow_pickle=False) as z:
            assert all(z[k].dtype != object for k in z.files)
    # a corrupted entry: the plan counts it as missing (what is readable), the run solves it again
    entries[0].write_bytes(b"not an npz")
    text, _, _ = _run(["run", str(scene), "--dry-run"], capsys)
    assert "1 reused from the cache, 1 to compute" in text
    _, err, _ = _run(["run", str(scene), "--out", str(tmp_path / "out3"), "--workers", "1"], capsys)
    assert "1 of 2 solves to compute" in err
    assert (tmp_path / "out3" / "report.md").read_text().count("1 reused from the cache") == 1
    # --no-cache neither reads nor writes
    text, _, _ = _run(["run", str(scene), "--dry-run", "--no-cache"], capsys)
    assert "0 reused from the cache, 2 to compute" in text


def test_run_on_a_real_local_dask_cluster(tmp_path, monkeypatch, capsys):
    """femgran run --scheduler: the FEM solves run on a Dask cluster (an in-process LocalCluster), land in
    the cache as a local run's do, and give the same modes; an unreachable scheduler is refused first."""
    import csv

    import distributed

    scene = tmp_path / "small.toml"
    scene.write_text(SMALL)
    monkeypatch.setenv("FEMGRAN_CACHE_DIR", str(tmp_path / "cache-dask"))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as c:
        _, err, _ = _run(["run", str(scene), "--out", str(tmp_path / "dask"), "--scheduler", c.scheduler_address],
                         capsys)
    assert "2 of 2 solves to compute" in err
    text, _, _ = _run(["run", str(scene), "--dry-run"], capsys)
    assert "2 reused from the cache, 0 to compute" in text  # the cluster's results were stored here
    monkeypatch.setenv("FEMGRAN_CACHE_DIR", str(tmp_path / "cache-local"))
    _run(["run", str(scene), "--out", str(tmp_path / "local"), "--workers", "1"], capsys)

    def modes(folder):
        with open(folder / "magnet_modes.csv") as fh:
            return [float(r["f_Hz"]) for r in csv.DictReader(fh)]

    assert modes(tmp_path / "dask") == pytest.approx(modes(tmp_path / "local"), rel=FEM_RTOL)
    assert main(["run", str(scene), "--out", str(tmp_path / "x"), "--scheduler", "tcp://127.0.0.1:9",
                 "--scheduler-timeout-s", "1"]) == 2
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("name, files", [
    ("magnet-modes", {"magnet_modes.csv", "compliance.csv", "report.md"}),
    ("sweep", {"substrate_table.csv", "report.md"}),
])
def test_example_scenes_run(tmp_path, cache, capsys, name, files):
    out = tmp_path / name
    _run(["run", str(scenes_dir() / f"{name}.toml"), "--out", str(out)], capsys)
    assert files <= {p.name for p in out.iterdir()}
    if name == "sweep":
        import csv

        with open(out / "substrate_table.csv") as fh:
            rows = list(csv.DictReader(fh))
        # 3 heights x 2 forces x 2 shear models x 51 frequencies; taller magnets are more compliant
        assert len(rows) == 3 * 2 * 2 * 51
        static = {float(r["H_mm"]): float(r["C_lat_m_per_N"]) for r in rows if float(r["f_Hz"]) == 0.0}
        assert static[10.0] < static[20.0] < static[30.0]
    else:
        import csv

        with open(out / "compliance.csv") as fh:
            rows = list(csv.DictReader(fh))
        c0 = float(rows[0]["C_lat_m_per_N"])
        assert float(rows[0]["f_Hz"]) == 0.0 and 3.3e-7 < c0 < 3.5e-7  # the tall magnet's face compliance


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_killed_run_leaves_no_output_and_recovers(tmp_path, sig):
    scene = tmp_path / "small.toml"
    scene.write_text(SMALL)
    out = tmp_path / "out"
    env = dict(os.environ, FEMGRAN_CACHE_DIR=str(tmp_path / "cache"))
    cmd = [sys.executable, "-m", "femgran", "run", str(scene), "--out", str(out), "--workers", "1"]
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    # killed once it says it starts the finite-element solves (a fixed sleep raced a fast machine, or a
    # mesh another test had just cached: the run was over before the signal)
    watchdog = threading.Timer(120.0, lambda: os.killpg(p.pid, signal.SIGKILL))
    watchdog.start()
    try:
        for line in p.stderr:
            if "solves to compute" in line:
                break
    finally:
        watchdog.cancel()
    time.sleep(0.2)  # inside the first solve
    os.killpg(p.pid, sig)
    p.communicate(timeout=60)
    assert p.returncode != 0
    assert not out.exists()  # nothing half-written in the output folder
    if sig == signal.SIGTERM:  # an orderly stop also removes its staging folder
        assert not list(tmp_path.glob(".out.stage-*"))
    # no partial cache entries (written by rename or not at all)
    assert not list((tmp_path / "cache").rglob("*.tmp"))
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (out / "report.md").exists()
    assert not list(tmp_path.glob(".out.stage-*"))  # a killed run's staging folder is cleaned up


@pytest.mark.slow
def test_paper_study(tmp_path, cache, capsys):
    """The default study end to end, against the library's independent paths; then warm.

    ``FEMGRAN_TEST_SEED_CACHE`` names a cache a cold ``femgran run`` has just filled (``.ci/run``
    sets it to its main job's): the test then starts from a copy of it instead of solving the
    magnets a second time, and every assertion on the study's numbers stays; the cold-against-warm
    timing is checked only from an empty cache.
    """
    import shutil

    from femgran.lattice.contact import paper_setup
    from femgran.lattice.features import ExtractorSettings
    from femgran.lattice import fit_substrate_shear, lower_gap_edge_Hz

    seed = os.environ.get("FEMGRAN_TEST_SEED_CACHE")
    if seed:
        shutil.copytree(seed, cache)
        # the answers above the solves are computed here, so the warm run below reads what this run recorded
        for kind in ("joint-test", "explanations", "figure"):
            shutil.rmtree(cache / "results" / kind, ignore_errors=True)
    out = tmp_path / "report"
    t = time.perf_counter()
    code = main(["run", "--out", str(out), "--json"])
    cold = time.perf_counter() - t
    res_text, err = capsys.readouterr()
    assert code == 0, err
    res = json.loads(res_text)
    assert set(res) >= {"magnets", "measured_gap_edge_Hz", "fitted_Kt_S"}
    assert res["measured_gap_edge_Hz"] == 1870
    keys = {"name", "D_mm", "H_mm", "f_flex1_Hz", "f_flex1_error_rel", "Kt_S_eff", "gap_edge_Hz", "verdict"}
    tall, short = res["magnets"]
    for m in (tall, short):
        assert keys <= set(m)
        assert set(m["gap_edge_Hz"]) == {"hertz_rigid", "hertz_fem", "rough_rigid", "rough_fem"}
        assert all(math.isfinite(v) for v in m["gap_edge_Hz"].values())
        assert 0 < m["f_flex1_error_rel"] < 2e-3
    assert tall["name"] == "tall" and short["name"] == "short"
    # rigid-magnet edges and the fit equal the rigid-substrate solver's
    hertz = paper_setup()
    assert tall["gap_edge_Hz"]["hertz_rigid"] == pytest.approx(lower_gap_edge_Hz(hertz), rel=1e-9)
    assert tall["gap_edge_Hz"]["rough_rigid"] == pytest.approx(lower_gap_edge_Hz(paper_setup(shear_model="rough")),
                                                               rel=1e-9)
    assert res["fitted_Kt_S"] == pytest.approx(fit_substrate_shear(1870.0, hertz), rel=1e-9)
    # the tall magnet is calibrated to the paper's 3.4 kHz; its compliance brings the edge near 1870 Hz
    assert tall["f_flex1_Hz"] == pytest.approx(3400, rel=2e-3)
    assert tall["gap_edge_Hz"]["hertz_fem"] < 0.6 * tall["gap_edge_Hz"]["hertz_rigid"]
    assert tall["gap_edge_Hz"]["rough_fem"] < tall["gap_edge_Hz"]["rough_rigid"]
    # the 4 mm magnet: K_eff within a few percent of the contact value
    assert short["Kt_S_eff"] == pytest.approx(short["Kt_S_contact"]["hertz"], rel=0.03)
    assert short["gap_edge_Hz"]["hertz_fem"] == pytest.approx(short["gap_edge_Hz"]["hertz_rigid"], rel=0.01)
    assert f"{tall['gap_edge_Hz']['hertz_fem']:.0f} Hz" in tall["verdict"]
    # the verdict rests on the dynamic edge (the coupled cell), the static one is a diagnostic
    assert tall["gap_edge_dynamic_Hz"] == pytest.approx(tall["gap_edge_coupled_Hz"], rel=1e-6)
    assert tall["gap_edge_dynamic_Hz"] < 0.93 * tall["gap_edge_Hz"]["hertz_fem"]
    assert tall["explains"] == (abs(tall["gap_edge_dynamic_Hz"] / 1870 - 1) <= 0.05)
    assert short["explains"] is False
    # the hypothesis test (issue 14's keys)
    hyps = {h["name"]: h for h in res["hypotheses"]}
    assert set(hyps) >= {"H0", "H1", "H2", "H3", "H1/clamped", "H1/glue", "H1/bead-bonded", "H1/bead-mass"}
    # the conventions of the paper's FEM: a bare or glued 4 mm magnet never reaches 22.7 kHz; a bonded bead
    # does near the D the tip-body Timoshenko cantilever puts it at (about 12.4 mm; 23.2 kHz at 12.7 mm)
    conv = {v["support"]: v for h in res["hypotheses"] if h["name"].startswith("H1/") for v in h["variants"]}
    assert conv["bead-bonded"]["D_mm"] == pytest.approx(12.4, rel=0.05)
    assert "no D" in hyps["H1/clamped"]["variants"][0]["note"]
    for h in hyps.values():
        assert {"name", "free_parameter", "observables", "consistent"} <= set(h)
        assert {"name", "value", "range", "in_range"} <= set(h["free_parameter"])
        for o in h["observables"]:
            assert {"name", "measured", "predicted", "residual_rel", "consistent"} <= set(o)
    # H2's fitted lambda is F / K̃_S of the 5-bead edge: of the order of the paper's 10 N / 2.37e6 N/m
    lam = hyps["H2"]["free_parameter"]["value"]
    assert 2.5 < lam < 5.0 and hyps["H2"]["free_parameter"]["in_range"]
    # H1: the edge fit D lies where the calibrated magnets' dynamic edges cross 1870 Hz
    sweep = [s for s in res["sweep"] if s["magnet"] == "tall" and s["support"] == "clamped"]
    assert all(abs(s["f_flex1_Hz"] / 3400 - 1) < 3e-4 for s in sweep)
    edges = [s["gap_edge_dynamic_Hz"] for s in sorted(sweep, key=lambda s: s["D_mm"])]
    assert all(a < b for a, b in zip(edges, edges[1:]))  # a wider calibrated magnet is stiffer
    assert 6 < hyps["H1"]["free_parameter"]["value"] < 16
    assert hyps["H0"]["consistent"] is False  # Hertz on rigid magnets misses the edge by far
    # without a [map] table the paper magnet search follows the D sweep's calibrated magnets: the pull
    # grows with the magnet (a wider calibrated magnet is also taller)
    contour = res["paper_magnet"]["contour"]
    assert [c["D_mm"] for c in contour] == [6.0, 8.0, 10.0, 12.0, 14.0, 16.0]
    assert all(a["F_N"] < b["F_N"] for a, b in zip(contour, contour[1:]))
    assert all(a["H_mm"] < b["H_mm"] for a, b in zip(contour, contour[1:]))
    # the joint test, the study's answer: every hypothesis judged on the paper's measurements over D, H,
    # polarity, support and drive; Hertz on rigid magnets misses the edge by far at any magnet of the grid
    joint = res["joint"]
    jh = {h["name"]: h for h in joint["hypotheses"]}
    assert set(jh) == {"H0", "H1", "H2", "H3"} and all(h["judged"] for h in jh.values())
    assert jh["H0"]["consistent"] is False and "edge" in jh["H0"]["best"]["failing"]
    edge0 = next(c for c in jh["H0"]["best"]["checks"] if c["name"] == "edge")
    assert edge0["predicted"] > 1.4 * 1870
    assert 0.01 < joint["tolerances"]["edge"]["total_rel"] < 0.03
    assert [m["name"] for m in joint["measurements"]] == ["F", "F0", "edge", "dip", "gaps", "short-weaker"]
    # numbers of the answer reproduced from their inputs: the tolerances, and λ at a best point that is a grid
    # point (solved exactly there: the fit at its forces and FEM magnet gives the same λ)
    from femgran.study.joint import JointContext, ModelFactory, fit_lambda_um, frequency_tolerances
    from femgran.study.scene import default_scene_path, load_scene

    scene = load_scene(default_scene_path())
    hs = scene.hypotheses
    ctx = JointContext(scene.study.f_range_Hz, scene.chain.loss_factor,
                       ExtractorSettings(prominence_dB=hs.prominence_dB, depth_dB=hs.depth_dB), nk=scene.study.nk)
    tol = frequency_tolerances(scene, ctx)
    for name in ("edge", "dip"):
        assert joint["tolerances"][name]["total_rel"] == pytest.approx(tol[name].total_rel, rel=1e-7)
    free = jh["H2"]["without_forces"]["best"]
    if free["D_mm"] in scene.joint.diameters_mm and free["H_mm"] in scene.joint.heights_mm:
        lam = fit_lambda_um(ModelFactory(scene, "rough", free["F_N"], free["F0_N"]), 1870.0, free["drive_kind"], ctx)
        assert lam == pytest.approx(free["lambda_um"], rel=1e-6)
    report_text = (out / "report.md").read_text()
    assert report_text.split("\n\n")[1] == "**Answer.** " + joint["answer"]  # the report opens with it
    # the README quotes the answer and its table as this run computes them, number for number
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert "> " + joint["answer"] in readme.splitlines()
    table = report_text.split("\n\n")[2].splitlines()
    assert table[0].startswith("| hypothesis | every measurement |") and len(table) == 6
    assert all(line in readme.splitlines() for line in table), "README.md's answer table is not this run's"
    flat = " ".join(readme.split())
    for d in joint["discriminators"]:  # "the 15-bead edge (1638 against 1962 Hz) ... spans 1592–1987 Hz"
        h1, h3 = (f"{d['predicted_Hz'][h]:.0f}" for h in ("H1", "H3"))
        assert f"({h1} against {h3} Hz" in flat, d["name"]
        r1 = d["predicted_range_Hz"]["H1"]
        assert f"{r1['lowest']:.0f}–{r1['highest']:.0f} Hz" in flat, d["name"]
    # the closest point's forces, solved there directly, agree with the grid's interpolation within the
    # direct solve's own error estimate (the grid's entries have theirs too)
    from femgran.fem.magnetostatics.array import array_force

    b1 = jh["H1"]["best"]
    direct = array_force(b1["D_mm"] * 1e-3, b1["H_mm"] * 1e-3, polarity=b1["polarity"], level=scene.joint.force_level)
    assert abs(direct.F_N / b1["F_N"] - 1) <= 2 * direct.F_error_estimate_rel
    assert abs(direct.F0_N / b1["F0_N"] - 1) <= 2 * direct.F0_error_estimate_rel
    assert (out / "joint.csv").exists()
    figures = ["joint_map.png", "explanations.png", "gap_edges.png", "dispersion.png", "coupled_tall.png",
               "coupled_short.png", "complex_bands.png", "chain_rigid.png", "chain_tall.png", "chain_short.png"]
    for f in figures:
        assert _png_ok(out / f), f
    report = (out / "report.md").read_text()
    for f in figures:
        assert f"]({f})" in report
    for csv_name in ("stiffness.csv", "magnet_modes.csv", "hypothesis.csv", "sweep.csv",
                     "substrate_table.csv", "dispersion.csv", "coupled_tall.csv", "complex_bands.csv",
                     "chain_spectra.csv", "provenance.json"):
        assert (out / csv_name).exists(), csv_name
    # warm: the plan reuses every solve and the run is much faster; the lattice-stage answers are read, not computed
    import femgran.study.run as study_run

    def not_again(*args, **kwargs):
        raise AssertionError("the warm run recomputed a result the cold run recorded")

    t = time.perf_counter()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(study_run, "joint_test", not_again)
        mp.setattr(study_run, "competing_explanations", not_again)
        assert main(["run", "--out", str(tmp_path / "warm"), "--json"]) == 0
    warm = time.perf_counter() - t
    assert json.loads(capsys.readouterr()[0]) == res
    prov = json.loads((tmp_path / "warm" / "provenance.json").read_text())
    assert all(j["cached"] for j in prov["plan"]["fem_jobs"]) and prov["reused_fem_solves"] == len({j["key"] for j in prov["plan"]["fem_jobs"]})
    # the lattice-stage answers were recorded (every class in them rebuildable): the warm JSON above is the cold one's
    for kind in ("joint-test", "explanations"):
        assert list((cache / "results" / kind).glob("*.npz")), kind
    # every figure copied from the cache, byte for byte the cold run's
    import re

    copied = re.search(r"figures [0-9.]+ \((\d+) of (\d+) copied from the cache\)", (tmp_path / "warm" / "report.md").read_text())
    assert copied and copied.group(1) == copied.group(2) and int(copied.group(1)) >= 5
    for png in out.glob("*.png"):
        assert (tmp_path / "warm" / png.name).read_bytes() == png.read_bytes(), png.name
    if not seed:
        assert warm < cold / 3


def test_two_level_error_closed_form():
    from femgran.fem.solution import two_level_error

    # f_h = 100, f_1.5h = 102.5, rate 2: error = 2.5 / (1.5^2 - 1) / 100 = 0.02
    assert two_level_error(100.0, 102.5, 1.5) == pytest.approx(0.02)
    assert two_level_error(100.0, 102.5, 2.0, rate=1.0) == pytest.approx(0.025)
    with pytest.raises(ValueError):
        two_level_error(100.0, 101.0, 1.0)


def test_unwritable_cache_is_said_once(tmp_path, monkeypatch, capsys):
    """FEMGRAN_CACHE_DIR pointing at a file: the run works, says once that nothing is cached."""
    bad = tmp_path / "a-file"
    bad.write_text("not a folder")
    monkeypatch.setenv("FEMGRAN_CACHE_DIR", str(bad))
    scene = tmp_path / "s.toml"
    scene.write_text(SMALL.replace('compute = ["magnet-modes", "compliance", "coupled-dispersion", "chain-spectrum"]',
                                   'compute = ["magnet-modes"]'))
    _, err, _ = _run(["run", str(scene), "--out", str(tmp_path / "o"), "--workers", "1"], capsys)
    assert err.count("cannot be written") == 1 and "nothing is cached" in err
    assert (tmp_path / "o" / "report.md").is_file()


TWO_MAGNETS = SMALL.replace('compute = ["magnet-modes", "compliance", "coupled-dispersion", "chain-spectrum"]',
                            'compute = ["magnet-modes"]') + """
[[magnets]]
name = "short"
diameter_mm = 10.0
height_mm = 4.0
"""  # the short magnet's solve is the slow one (~20 s): an interrupt must not wait for it


def _children(pid: int) -> set:
    """Pids whose parent is ``pid`` (from /proc)."""
    out = set()
    for st in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = st.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(st.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _start_run(tmp_path, workers: int):
    scene = tmp_path / "two.toml"
    scene.write_text(TWO_MAGNETS)
    env = dict(os.environ, FEMGRAN_CACHE_DIR=str(tmp_path / "cache"))
    cmd = [sys.executable, "-m", "femgran", "run", str(scene), "--out", str(tmp_path / "out"),
           "--workers", str(workers)]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True), cmd, env


def _wait_for(cond, timeout: float) -> bool:
    t = time.perf_counter()
    while time.perf_counter() - t < timeout:
        if cond():
            return True
        time.sleep(0.1)
    return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigkill_of_the_parent_leaves_no_worker(tmp_path):
    p, _, _ = _start_run(tmp_path, 2)
    assert _wait_for(lambda: len(_children(p.pid)) >= 2, 60), "the workers did not start"
    time.sleep(1.0)
    kids = _children(p.pid)
    p.kill()  # the parent alone, not its process group
    p.communicate(timeout=30)
    assert _wait_for(lambda: not any(_alive(k) for k in kids), 10), "workers outlived their parent"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigterm_stops_promptly_and_keeps_finished_jobs(tmp_path):
    p, cmd, env = _start_run(tmp_path, 2)
    results = tmp_path / "cache" / "results" / "magnet-solution"
    assert _wait_for(lambda: len(list(results.glob("*.npz"))) >= 1, 240), "no solve finished"
    kids = _children(p.pid)
    t = time.perf_counter()
    p.send_signal(signal.SIGTERM)  # the parent alone
    p.communicate(timeout=60)
    stopped = time.perf_counter() - t
    assert p.returncode == 130
    # measured: 0.4 s; waiting for the running and queued solves instead took 10 s here (43 s on the paper)
    assert stopped < 5, f"SIGTERM took {stopped:.1f} s"
    assert _wait_for(lambda: not any(_alive(k) for k in kids), 10)
    kept = len(list(results.glob("*.npz")))
    assert kept >= 1 and not (tmp_path / "out").exists()
    r = subprocess.run(cmd[:5] + ["--dry-run"], env=env, capture_output=True, text=True, timeout=120)
    assert f"{kept} reused from the cache" in r.stdout


def test_two_concurrent_runs_solve_each_job_once(tmp_path):
    """Two runs of one scene on one cold cache: every FEM job is solved by one of them, read by the other."""
    scene = tmp_path / "s.toml"
    scene.write_text(TWO_MAGNETS)
    env = dict(os.environ, FEMGRAN_CACHE_DIR=str(tmp_path / "cache"))
    runs = [subprocess.Popen([sys.executable, "-m", "femgran", "run", str(scene), "--out", str(tmp_path / f"o{i}"),
                              "--workers", "1"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for i in (1, 2)]
    errs = [p.communicate(timeout=600)[1] for p in runs]
    assert all(p.returncode == 0 for p in runs), errs
    solved = []
    for e in errs:
        line = next(ln for ln in e.splitlines() if "solved by this run" in ln)
        solved.append(int(line.split("finite elements: ")[1].split()[0]))
    n_jobs = len(list((tmp_path / "cache" / "results" / "magnet-solution").glob("*.npz")))
    assert n_jobs == 4 and sum(solved) == n_jobs, errs  # tall, short and their coarser twins: each once
    r1, r2 = ((tmp_path / f"o{i}" / "report.md").read_text() for i in (1, 2))
    strip = lambda t: [ln for ln in t.splitlines() if "Timings" not in ln and "reused" not in ln]  # noqa: E731
    assert strip(r1) == strip(r2)


def test_memo_inputs_of_the_solutions_are_what_they_are_not_whether_they_were_cached():
    """A cold run's plan finds its jobs missing and the warm run's finds them cached: the sweep's memo key
    (``Solutions.content``) must be the same for both, or the first warm run recomputes it."""
    from dataclasses import replace

    from femgran._codec import content_digest
    from femgran.fem.magnet import MagnetSpec
    from femgran.study.plan import FemJob, Solutions

    job = FemJob("magnet", "tall", MagnetSpec(diameter=10e-3, height=42.94e-3), 2e4, 4, True, "k1", cached=False)
    sol = {"f1": np.array([3.5e3, 2.2e4])}
    cold, warm = Solutions(((job, sol),)), Solutions(((replace(job, cached=True), sol),))
    assert content_digest(cold.content()) == content_digest(warm.content())
    other = Solutions(((replace(job, key="k2"), sol),))
    assert content_digest(other.content()) != content_digest(cold.content())
