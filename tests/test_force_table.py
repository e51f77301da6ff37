"""The bead's pull over magnet geometries (femgran.fem.magnetostatics.force_table, ``femgran force-table``).

A coarse mesh (level 4, about 1 s an entry) and a 2 x 2 grid: the table against direct
``bead_force`` calls, the cache, serial against parallel, the physics' trend, the command.
"""

import csv
import json

import numpy as np
import pytest
from _support import FEM_RTOL  # noqa: E402

from femgran._cache import ResultCache, result_key  # noqa: E402
from femgran.cli import main  # noqa: E402
from femgran.cli import force as force_cli  # noqa: E402
from femgran.fem.magnetostatics import BH_CURVES, ForceTable, bead_force, force_table  # noqa: E402
from femgran.fem.magnetostatics.table import (  # noqa: E402
    CACHE_KIND, GAP_RANGE_REL, RATIO_RANGE, check_table_inputs, force_key_inputs,
)

pytestmark = pytest.mark.gmsh

LEVEL = 4.0
D_MM, H_MM = (8.0, 10.0), (4.0, 10.0)
D, H = [d * 1e-3 for d in D_MM], [h * 1e-3 for h in H_MM]  # as the command converts them: the same cache keys
KW = dict(Br_T=1.37, recoil_mu=1.05, bead_diameter=15.875e-3, bead_mu_r=None, bead_bh="steel-440C", gap=0.0,
          level=LEVEL)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("femgran-cache")


@pytest.fixture(scope="module")
def serial(cache_dir):
    return force_table(D, H, **KW, workers=1, cache=ResultCache(cache_dir), progress=False)


def test_entries_equal_direct_bead_force_calls(serial):
    assert isinstance(serial, ForceTable) and serial.shape == (2, 2) and serial.n_cached == 0
    assert serial.F_N.shape == serial.F_error_estimate_rel.shape == serial.B_face_center_T.shape == (2, 2)
    for i, d in enumerate(D):
        for j, h in enumerate(H):
            r = bead_force(d, h, **KW)
            assert serial.F_N[i, j] == pytest.approx(r.F_N, rel=FEM_RTOL)
            assert serial.F_error_estimate_rel[i, j] == pytest.approx(r.F_error_estimate_rel, rel=1e-9)
            assert serial.B_face_center_T[i, j] == pytest.approx(r.B_face_center_T, rel=FEM_RTOL)
            assert serial.ndof[i, j] == r.ndof
    assert np.all(serial.F_error_estimate_rel < 1e-2) and "Frohlich" in serial.method
    with pytest.raises(ValueError):  # frozen arrays
        serial.F_N[0, 0] = 0.0


def test_more_magnet_pulls_harder(serial):
    F = serial.F_N
    assert np.all(np.diff(F, axis=1) > 0), F  # taller at fixed diameter
    assert np.all(np.diff(F, axis=0) > 0), F  # wider at fixed height
    assert np.all(F > 1.0) and np.all(F < 50.0)  # a few to tens of newtons for a 5/8 in bead


def test_second_call_reads_every_entry_from_the_cache(serial, cache_dir):
    again = force_table(D, H, **KW, workers=2, cache=ResultCache(cache_dir), progress=False)
    assert again.n_cached == 4
    for k in ("F_N", "F_error_estimate_rel", "B_face_center_T", "ndof"):
        assert np.array_equal(getattr(again, k), getattr(serial, k)), k  # npz holds the float64 exactly
    part = force_table(D[:1], H[::-1], **KW, workers=1, cache=ResultCache(cache_dir), progress=False)
    assert part.n_cached == 2 and np.array_equal(part.F_N, serial.F_N[:1, ::-1])  # any sub-grid, any order
    key = result_key(CACHE_KIND, force_key_inputs(D[0], H[0], **KW))
    arrays, meta = ResultCache(cache_dir).load(CACHE_KIND, key)
    assert float(arrays["F_N"]) == serial.F_N[0, 0] and meta["inputs"]["format"] >= 1


def test_parallel_and_serial_give_identical_numbers(serial):
    par = force_table(D, H, **KW, workers=2, cache=ResultCache(enabled=False), progress=False)
    assert par.n_cached == 0
    np.testing.assert_allclose(par.F_N, serial.F_N, rtol=FEM_RTOL, atol=0)
    np.testing.assert_allclose(par.B_face_center_T, serial.B_face_center_T, rtol=FEM_RTOL, atol=0)
    np.testing.assert_allclose(par.F_error_estimate_rel, serial.F_error_estimate_rel, rtol=1e-9, atol=0)


def test_the_key_holds_every_input_that_defines_F():
    base = force_key_inputs(D[0], H[0], **KW)
    k0 = result_key(CACHE_KIND, base)
    for change in ({"level": 2.0}, {"gap": 5e-5}, {"bead_mu_r": 100.0}, {"Br_T": 1.3}, {"recoil_mu": 1.0},
                   {"bead_diameter": 12e-3}):
        assert result_key(CACHE_KIND, force_key_inputs(D[0], H[0], **{**KW, **change})) != k0, change
    assert result_key(CACHE_KIND, force_key_inputs(D[1], H[0], **KW)) != k0
    same = force_key_inputs(D[0], H[0], **{**KW, "bead_bh": BH_CURVES["steel-440C"]})  # the named curve's values
    assert result_key(CACHE_KIND, same) == k0


def test_limits_agree_with_bead_force():
    lo, hi = RATIO_RANGE
    d = 10e-3
    for h in (0.99 * lo * d, 1.01 * hi * d):
        with pytest.raises(ValueError, match="height / diameter"):
            bead_force(d, h)
    check_table_inputs([d], [1.01 * lo * d, 0.99 * hi * d])  # inside: accepted
    with pytest.raises(ValueError, match="bead_diameter / diameter"):
        bead_force(d, d, bead_diameter=0.99 * lo * d)
    L = max(d / 2, 4e-3, 15.875e-3 / 2)
    with pytest.raises(ValueError, match="gap"):
        bead_force(d, 4e-3, gap=0.99 * GAP_RANGE_REL[0] * L)
    check_table_inputs([d], [4e-3], gap=1.01 * GAP_RANGE_REL[0] * L)


@pytest.mark.parametrize("kw, name", [
    ({"diameters": []}, "diameters"), ({"heights": [4e-3, -1.0]}, "heights"),
    ({"heights": [float("nan")]}, "heights"), ({"heights": [5e-5]}, "height / diameter"),
    ({"bead_mu_r": 0.5}, "bead_mu_r"), ({"bead_bh": "wood"}, "bead_bh"), ({"gap": -1e-6}, "gap"),
    ({"level": 0.0}, "level"), ({"workers": 0}, "workers"), ({"Br_T": 20.0}, "Br_T"),
])
def test_bad_library_input_names_the_parameter(kw, name, tmp_path):
    args = {"diameters": [10e-3], "heights": [4e-3], **KW, "cache": ResultCache(tmp_path), "progress": False, **kw}
    with pytest.raises(ValueError, match=name):
        force_table(args.pop("diameters"), args.pop("heights"), **args)
    assert not any((tmp_path / "results").rglob("*.npz"))  # nothing computed


def test_command_writes_its_three_files(serial, cache_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("FEMGRAN_CACHE_DIR", str(cache_dir))
    out = tmp_path / "table"
    argv = ["force-table", "--diameters-mm", *map(str, D_MM), "--heights-mm", *map(str, H_MM),
            "--level", str(LEVEL), "--workers", "1", "--out", str(out), "--json"]
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    assert set(res) == set(force_cli.TABLE_KEYS)
    assert res["rows"] == res["geometries"] == 4 and res["cached"] == 4 and res["csv"] == "force_table.csv"
    assert {"force_table.csv", "force_table.json", "provenance.json"} <= {p.name for p in out.iterdir()}
    with open(out / "force_table.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == force_cli.FORCE_TABLE_COLUMNS and len(rows) == 4
    assert [(float(r["D_mm"]), float(r["H_mm"])) for r in rows] == [(d, h) for d in D_MM for h in H_MM]
    np.testing.assert_allclose([float(r["F_N"]) for r in rows], serial.F_N.ravel(), rtol=1e-9)
    side = json.loads((out / "force_table.json").read_text())
    assert side["command"] == "force-table" and side["units"]["F_N"] == "N" and len(side["per_geometry"]) == 4
    assert json.loads((out / "provenance.json").read_text())["inputs"]["diameters_mm"] == list(D_MM)


@pytest.mark.parametrize("extra, name", [
    (["--diameters-mm", "10", "-1", "--heights-mm", "4"], "--diameters-mm"),
    (["--diameters-mm", "10", "--heights-mm", "0.05"], "--heights-mm"),
    (["--diameters-mm", "10", "--heights-mm", "4", "--bead-diameter-mm", "0.05"], "--bead-diameter-mm"),
    (["--diameters-mm", "10", "--heights-mm", "4", "--bead-mu-r", "0.5"], "--bead-mu-r"),
    (["--diameters-mm", "10", "--heights-mm", "4", "--gap-um", "-3"], "--gap-um"),
    (["--diameters-mm", "10", "--heights-mm", "4", "--gap-um", "1e-5"], "--gap-um"),
    (["--diameters-mm", "10", "--heights-mm", "4", "--workers", "0"], "--workers"),
    (["--diameters-mm", "10", "--heights-mm", "4", "--Br-T", "0"], "--Br-T"),
    (["--diameters-mm", "10", "--heights-mm", "4", "--level", "0"], "--level"),
    (["--diameters-mm", "10", "--heights-mm", "4", "--level", "0.01"], "--force"),  # the size guard: ~100 GB
    (["--diameters-mm", *map(str, range(5, 25)), "--heights-mm", *map(str, range(4, 24))], "--force"),  # hours
])
def test_command_bad_input_exits_2_naming_the_option(extra, name, tmp_path, monkeypatch, capsys):
    def no_work(*a, **k):
        raise AssertionError("force_table called before the options were checked")

    monkeypatch.setattr(force_cli, "force_table", no_work)
    monkeypatch.setenv("FEMGRAN_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "table"
    assert main(["force-table", *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert name in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_command_needs_out(capsys):
    assert main(["force-table", "--diameters-mm", "10", "--heights-mm", "4"]) == 2
    assert "--out" in capsys.readouterr().err
