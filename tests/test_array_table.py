"""The array-force table (issue 20): cached entries, the measured-force contours, the command.

The table's machinery is checked with a planted entry function whose F(D, H) and F0(D, H) are
closed forms, so the contours have exact answers; one real entry checks the plumbing to
:func:`array_force` itself.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

import pytest

import femgran.fem.magnetostatics.array_table as at
from femgran._cache import ResultCache
from femgran.cli import main
from femgran.cli.array_force_table import ARRAY_TABLE_COLUMNS
from femgran.fem.magnetostatics.array import ArrayForceResult


def _planted(D, H, polarity, kw):
    """F = 10 N (D / 8 mm)^2 sqrt(H / 4 mm); F0 = +-4 N (D / 8 mm)^3 (attract when alternating)."""
    F = 10.0 * (D / 8e-3) ** 2 * math.sqrt(H / 4e-3)
    F0 = (4.0 if polarity == "alternating" else -1.0) * (D / 8e-3) ** 3
    n = kw["beads"]
    return ArrayForceResult(F_N=F, F0_N=F0, F_N_per_bead=(F,) * n, F0_N_per_contact=(F0,) * (n - 1),
                            F_error_estimate_rel=1e-3, F0_error_estimate_rel=1e-2, polarity=polarity, beads=n,
                            diameter_mm=D * 1e3, height_mm=H * 1e3, gap_um=0.0, flat_radius_um=(60.0, 50.0),
                            ndof=1000, timings_s={"total": 0.0}, F_fine_N=F, F0_fine_N=F0, F_coarse_N=F,
                            F0_coarse_N=F0, newton_iterations=3, method="planted")


@pytest.fixture
def planted(monkeypatch):
    calls = []

    def entry(D, H, polarity, kw, mesh_folder=None):
        calls.append((D, H, polarity))
        return _planted(D, H, polarity, kw)

    monkeypatch.setattr(at, "_entry", entry)
    return calls


def test_entries_are_cached_and_the_contours_are_the_closed_forms(planted, tmp_path):
    cache = ResultCache(tmp_path)
    D = [6e-3, 7e-3, 8e-3, 9e-3, 10e-3]
    H = [2e-3, 4e-3, 8e-3, 16e-3]
    tab = at.array_force_table(D, H, beads=3, workers=1, cache=cache, progress=False)
    assert len(planted) == 2 * 5 * 4 and tab.n_cached == 0
    assert tab.F_N.shape == (2, 5, 4)
    again = at.array_force_table(D, H, beads=3, workers=1, cache=cache, progress=False)
    assert len(planted) == 40 and again.n_cached == 40
    np.testing.assert_array_equal(again.F_N, tab.F_N)
    # F = 10 N: H = 4 mm (8 mm / D)^4; the contour interpolates linearly in log H, which is exact for a power law
    # only where F is linear in log H: compare with the closed form to the interpolation's error
    for D_mm, H_mm in tab.contour("F_N", 10.0, "alternating"):
        assert H_mm == pytest.approx(4.0 * (8.0 / D_mm) ** 4, rel=0.05)
    # D = 10 mm needs H = 1.6 mm, below the grid: left out
    assert [round(d, 6) for d, _ in tab.contour("F_N", 10.0, "alternating")] == [6.0, 7.0, 8.0, 9.0]
    # F0 does not depend on H: no column crosses 4 N (it is 4 N at D = 8 mm for every H), equal polarity repels
    assert tab.contour("F0_N", 3.0, "equal") == ()
    assert np.all(tab.F0_N[1] < 0) and np.all(tab.F0_N[0] > 0)


def test_a_forged_cache_entry_is_computed_again(planted, tmp_path, capsys):
    cache = ResultCache(tmp_path)
    at.array_force_table([8e-3], [4e-3], polarities=("equal",), beads=3, workers=1, cache=cache, progress=False)
    key = next(iter((tmp_path / "results" / at.ARRAY_CACHE_KIND).glob("*.npz"))).stem
    arrays, meta = cache.load(at.ARRAY_CACHE_KIND, key)
    meta["result"]["F_N"] = -1e300  # a consistent entry (its digest is rewritten) with a non-physical pull
    cache.store(at.ARRAY_CACHE_KIND, key, arrays, meta)
    tab = at.array_force_table([8e-3], [4e-3], polarities=("equal",), beads=3, workers=1, cache=cache,
                               progress=False)
    assert tab.n_cached == 0 and tab.F_N[0, 0, 0] == pytest.approx(10.0)
    assert "failed its check" in capsys.readouterr().err


@pytest.mark.parametrize("kw, words", [
    (dict(diameters=[16e-3], heights=[4e-3]), "bead pitch"),
    (dict(diameters=[-1e-3], heights=[4e-3]), "diameters"),
    (dict(diameters=[8e-3], heights=[4e-3], polarities=("north",)), "polarities"),
    (dict(diameters=[8e-3], heights=[4e-3], workers=0), "workers"),
])
def test_bad_table_input_is_refused_before_any_work(kw, words, planted):
    with pytest.raises(ValueError, match=words):
        at.array_force_table(**kw, cache=ResultCache(enabled=False), progress=False)
    assert planted == []


def test_the_command_writes_table_figure_and_provenance(planted, tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["array-force-table", "--diameters-mm", "7", "8", "9", "--heights-mm", "2", "4", "8", "--beads", "3",
            "--workers", "1", "--out", str(out), "--json", "--force"]  # the guard prices real entries
    assert main(argv) == 0, capsys.readouterr().err
    res = json.loads(capsys.readouterr().out)
    assert res["rows"] == 18 and res["cached"] == 0
    assert sorted(p.name for p in out.iterdir()) == ["array_force_table.csv", "array_force_table.json",
                                                     "array_forces.png", "provenance.json"]
    rows = (out / "array_force_table.csv").read_text().splitlines()
    assert rows[0].split(",") == ARRAY_TABLE_COLUMNS
    assert len(rows) == 19
    assert [round(d, 6) for d, _ in res["contours_mm"]["alternating"]["F"]] == [7.0, 8.0, 9.0]
    assert (out / "array_forces.png").stat().st_size > 10_000


def test_the_command_refuses_bad_input_in_one_line(tmp_path, capsys, planted):
    for extra in (["--beads", "0"], ["--gap-um", "-1"], ["--diameters-mm", "0"]):
        argv = ["array-force-table", "--diameters-mm", "8", "--heights-mm", "4", "--out", str(tmp_path / "o")]
        argv = argv[:2] + extra[1:] + argv[3:] if extra[0] == "--diameters-mm" else argv + extra
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "o").exists() and planted == []


@pytest.mark.slow
def test_a_real_entry_is_array_force_itself(tmp_path):
    """One entry through the table (cache, worker plumbing) equals a direct array_force call."""
    from femgran.fem.magnetostatics.array import array_force

    kw = dict(beads=1, level=3.0, bead_mu_r=1000.0, gap=1e-3)
    tab = at.array_force_table([8e-3], [8e-3], polarities=("equal",), workers=1, cache=ResultCache(tmp_path),
                               progress=False, **kw)
    direct = array_force(8e-3, 8e-3, polarity="equal", **kw)
    assert tab.F_N[0, 0, 0] == pytest.approx(direct.F_N, rel=1e-7)  # one solve, two routes to it: round-off


def test_the_polarities_share_the_first_mesh_and_nothing_else(tmp_path, monkeypatch):
    """The flat-finding solve's mesh depends on the geometry only: the second polarity reads the first's (5 meshes
    for the two entries, not 6), the shared meshes are gone when the table is done, and its forces are those of
    meshing anew (to 1e-9: a mesh that differed would move them by its discretisation error, 1e-4 and more;
    PARDISO's threads may move the last bits)."""
    from femgran.fem.magnetostatics import array as arr
    from femgran.fem.magnetostatics.array import ARRAY_MESH_KIND, array_force

    meshed = []
    mesher = arr._gmsh_array_mesh
    monkeypatch.setattr(arr, "_gmsh_array_mesh", lambda g: meshed.append(g) or mesher(g))
    kw = dict(beads=2, level=8.0)
    cache = ResultCache(tmp_path)
    tab = at.array_force_table([10e-3], [4e-3], workers=1, cache=cache, progress=False, **kw)
    assert len(meshed) == 5  # alternating: the flat-finding mesh, the fine and the coarse; equal: the last two
    assert not list(tmp_path.rglob(f"{ARRAY_MESH_KIND}/*.npz")) and not list(tmp_path.glob(".array-meshes-*"))
    monkeypatch.setattr(arr, "_gmsh_array_mesh", mesher)
    for p, pol in enumerate(tab.polarities):
        fresh = array_force(10e-3, 4e-3, polarity=pol, **kw)
        assert tab.F_N[p, 0, 0] == pytest.approx(fresh.F_N, rel=1e-9), pol
        assert tab.F0_N[p, 0, 0] == pytest.approx(fresh.F0_N, rel=1e-9), pol


def test_a_killed_tables_mesh_folder_is_removed_by_the_next(tmp_path):
    """A table killed mid-way leaves its mesh folder: the next table on this host removes it when its process is
    gone, and leaves a live process's and another host's alone."""
    import socket
    import subprocess
    import sys

    host = socket.gethostname().replace("@", "_")
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    dead = tmp_path / f".array-meshes-{gone}@{host}@abc"
    live = tmp_path / f".array-meshes-{os.getpid()}@{host}@def"
    other = tmp_path / f".array-meshes-{gone}@not-{host}@ghi"
    for d in (dead, live, other):
        (d / "results").mkdir(parents=True)
    made = at._mesh_folder(tmp_path)
    assert not dead.exists() and live.exists() and other.exists()
    assert made is not None and os.path.isdir(made) and f"{os.getpid()}@{host}@" in made


# ----------------------------------------------------------------------------- the scene: F_N = "magnetic-array"

ARRAY_SCENE = """
[study]
compute = ["magnet-modes"]
[beads]
diameter_mm = 15.875
[contacts]
F0_N = 4.0
F_N = 10.0
[[magnets]]
name = "short"
diameter_mm = 8
height_mm = 4
F_N = "magnetic-array"
polarity = "{polarity}"
array_beads = 3
"""


def test_a_scene_magnet_takes_F_and_F0_from_the_array(planted, tmp_path):
    """The chain on the magnet gets the array's F (bead-magnet) and F0 (bead-bead) in its contact stiffnesses."""
    from femgran.lattice import paper_setup
    from femgran.study import parse_scene, plan_scene, run_study

    scene = parse_scene(ARRAY_SCENE.format(polarity="alternating"))
    assert scene.magnets[0].F_N == "magnetic-array" and scene.magnets[0].array_beads == 3
    cache = ResultCache(tmp_path)
    plan = plan_scene(scene, cache)
    assert any("array magnetostatics" in s for s in plan.lattice_steps)
    res = run_study(plan, cache=cache, workers=1, progress=False)
    mr = res.magnets[0]
    want = _planted(8e-3, 4e-3, "alternating", {"beads": 3})  # F = 10 N, F0 = 4 N at D = 8, H = 4 mm
    assert mr.F_N == pytest.approx(want.F_N) and mr.F0_N == pytest.approx(want.F0_N)
    ref = paper_setup(F0=want.F0_N, F=want.F_N)
    assert mr.setup.K_N == pytest.approx(ref.K_N, rel=1e-12) and mr.setup.Kt_S == pytest.approx(ref.Kt_S, rel=1e-12)


def test_repelling_beads_fail_the_study_by_name(planted, tmp_path):
    from femgran.errors import ComputationError
    from femgran.study import parse_scene, plan_scene, run_study

    scene = parse_scene(ARRAY_SCENE.format(polarity="equal"))
    cache = ResultCache(tmp_path)
    with pytest.raises(ComputationError, match="short.*repel"):
        run_study(plan_scene(scene, cache), cache=cache, workers=1, progress=False)


def test_polarity_without_the_array_force_is_refused():
    from femgran.study import SceneError, parse_scene

    with pytest.raises(SceneError, match="polarity.*magnetic-array"):
        parse_scene(ARRAY_SCENE.format(polarity="equal").replace('F_N = "magnetic-array"\n', ""))


def _planted_entry(D, H, polarity, kw, mesh_folder=None):  # module level: a Dask worker unpickles it by name
    return _planted(D, H, polarity, kw)


def test_the_table_runs_on_a_real_local_dask_cluster(tmp_path, monkeypatch):
    """The same entries from a Dask scheduler as from local processes (an in-process LocalCluster)."""
    import distributed

    monkeypatch.setattr(at, "_entry", _planted_entry)
    D, H = [7e-3, 8e-3], [4e-3, 8e-3]
    local = at.array_force_table(D, H, beads=3, workers=1, cache=ResultCache(enabled=False), progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as c:
        remote = at.array_force_table(D, H, beads=3, cache=ResultCache(tmp_path), progress=False,
                                      scheduler=c.scheduler_address)
    np.testing.assert_array_equal(remote.F_N, local.F_N)
    np.testing.assert_array_equal(remote.F0_N, local.F0_N)
    with pytest.raises(ValueError, match="cannot reach the Dask scheduler"):
        at.array_force_table([9e-3], H, beads=3, cache=ResultCache(enabled=False), progress=False,
                             scheduler="tcp://127.0.0.1:9", scheduler_timeout_s=1)
