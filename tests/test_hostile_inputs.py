"""The fast subset of tests/hostile_sweep.py, in-process through ``femgran.cli.main``.

The case list and the classifier come from the sweep module (``python tests/hostile_sweep.py``
runs all of it, each case in a subprocess). Only the cases of its ``QUICK`` list run here:
no finite elements, no large output. The contract (DESIGN §8-9): bad input -> exit 2
and one stderr line before any work, no output folder; a failed computation -> exit 1,
one line; valid input -> exit 0, a JSON object without NaN or inf; never a traceback.
"""

import re
import sys
import time
import warnings
from pathlib import Path

import pytest

import hostile_sweep as hostile
from femgran.cli import main

_ROOT = Path(__file__).resolve().parents[1]
QUICK_CASES = [c for c in hostile.CASES if c.inproc]


def test_the_sweep_is_large_and_covers_every_command():
    commands = {c.argv[0] for c in hostile.CASES if c.argv}
    assert commands >= {"stiffness", "dispersion", "fit-shear", "modes", "calibrate", "convergence", "compliance",
                        "coupled", "complex-bands", "chain", "substrate", "table", "run"}
    assert len([c for c in hostile.CASES if c.scene is None]) >= 200
    assert len([c for c in hostile.CASES if c.scene is not None]) >= 25
    assert 25 <= len(QUICK_CASES) <= 40
    assert not any(c.fem for c in QUICK_CASES)


@pytest.mark.parametrize("case", QUICK_CASES, ids=[c.name for c in QUICK_CASES])
def test_hostile_input_keeps_the_contract(case, tmp_path, monkeypatch, capsys):
    cwd, cache = tmp_path / "cwd", tmp_path / "cache"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    monkeypatch.setenv("FEMGRAN_CACHE_DIR", str(cache))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    scene = hostile.prepare(case, cwd)
    argv = hostile.argv_of(case, scene)
    out = hostile.out_path_of(argv, cwd)
    before = hostile.snapshot(cwd)
    t = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")  # as the console script shows them
        try:
            code = main(argv)
        except BaseException as exc:  # noqa: BLE001 - anything escaping main() breaks the contract
            pytest.fail(f"{type(exc).__name__} escaped main({argv}): {exc}")
    elapsed = time.perf_counter() - t
    stdout, stderr = capsys.readouterr()
    # a warning is printed on stderr by the console script: it counts as a line there
    stderr = "".join(warnings.formatwarning(w.message, w.category, w.filename, w.lineno) for w in caught) + stderr
    after = hostile.snapshot(cwd)
    cache_files = sum(1 for p in cache.rglob("*") if p.is_file()) if cache.exists() else 0
    cls, problems = hostile.classify(case, code, stdout, stderr, elapsed, cwd, before, after, out, cache_files)
    assert cls != "VIOLATION", f"exit {code}; {'; '.join(problems)}; stderr: {stderr.strip()[:300]}"


# ----------------------------------------------------------------------------- values that used to pass validation
# and overflow later, unbounded modal cut-offs, the table's geometries, huge frequency lists (issue 12)

_MANY_F = ["--f-Hz"] + ["1000"] * 100_001

REFUSED_UP_FRONT = [
    # (id, argv, words the one line must contain)
    ("stiffness-eta2-huge", ["stiffness", "--eta2", "1e300"], ["--eta2", "[0, 1e+06]"]),
    ("chain-eta2-huge", ["chain", "--beads", "3", "--f-Hz", "1000", "--eta2", "1e300"], ["--eta2"]),
    ("dispersion-p-huge", ["dispersion", "--nk", "5", "--p", "1e300"], ["--p", "thin shell"]),
    ("fit-shear-p-huge", ["fit-shear", "--p", "1e300"], ["--p", "homogeneous sphere"]),
    ("complex-bands-p-tiny", ["complex-bands", "--f-Hz", "1000", "--p", "1e-300"], ["--p", "[1.5, 1e+06]"]),
    ("dispersion-bead-huge", ["dispersion", "--nk", "5", "--bead-diameter-mm", "1e300"],
     ["--bead-diameter-mm", "1 um to 1 m"]),
    ("stiffness-bead-tiny", ["stiffness", "--bead-diameter-mm", "1e-300"], ["--bead-diameter-mm", "mm"]),
    ("chain-bead-tiny", ["chain", "--beads", "3", "--f-Hz", "1000", "--bead-diameter-mm", "1e-300"],
     ["--bead-diameter-mm"]),
    ("stiffness-F-huge", ["stiffness", "--F-N", "1e300"], ["--F-N", "Hertz contact radius", "bead radius"]),
    ("dispersion-F0-huge", ["dispersion", "--nk", "5", "--F0-N", "1e300"], ["--F0-N", "Hertz"]),
    ("complex-bands-F-huge", ["complex-bands", "--f-Hz", "1000", "--F-N", "1e300"], ["--F-N"]),
    ("coupled-F-huge", ["coupled", "--nk", "5", "--F-N", "1e300"], ["--F-N", "Hertz"]),
    ("substrate-F-huge", ["substrate", "--F-N", "1e300"], ["--F-N", "Hertz"]),
    ("fit-shear-F0-tiny", ["fit-shear", "--F0-N", "1e-300"], ["--F0-N", "x the bead-bead K_S"]),
    ("dispersion-KtS-huge", ["dispersion", "--nk", "5", "--Kt-S-N-per-m", "1e300"], ["--Kt-S-N-per-m", "K_S"]),
    ("stiffness-lambda-tiny", ["stiffness", "--shear-model", "rough", "--lambda-um", "1e-300"], ["--lambda-um"]),
    ("chain-loss-huge", ["chain", "--beads", "3", "--f-Hz", "1000", "--loss-factor", "1e300"],
     ["--loss-factor", "[0, 1]"]),
    ("compliance-f-inf", ["compliance", "--f-Hz", "inf"], ["--f-Hz", "finite"]),
    ("compliance-f-1e12", ["compliance", "--f-Hz", "1e12"], ["--f-Hz", "240", "below"]),
    ("compliance-f-1e6", ["compliance", "--f-Hz", "1e6"], ["--f-Hz", "modes", "Hz"]),
    ("compliance-mesh-f-1e12", ["compliance", "--mesh", str(_ROOT / "meshes" / "tall_D10mm_H42.94mm.vtu"),
                                "--interface", "3", "--fix", "2:xyz", "--f-Hz", "1e12"], ["--f-Hz", "240", "cm^3"]),
    ("coupled-cutoff-1e12", ["coupled", "--nk", "5", "--cutoff-factor", "1e12"], ["--cutoff-factor", "240"]),
    ("chain-fem-f-1e12", ["chain", "--substrate", "fem", "--beads", "3", "--f-Hz", "1e12"], ["--f-Hz", "1e+09 Hz"]),
    ("chain-fem-f-1e7", ["chain", "--substrate", "fem", "--beads", "3", "--f-Hz", "1e7"], ["--substrate fem", "240"]),
    ("complex-bands-fem-f-1e7", ["complex-bands", "--substrate", "fem", "--f-Hz", "1e7"], ["240", "below"]),
    ("table-f-1e12", ["table", "--workers", "1", "--f-Hz", "1e12"], ["1e+12", "240"]),
    ("table-heights-aspect", ["table", "--workers", "1", "--heights-mm", "1e9"], ["--heights-mm", "H/D"]),
    ("table-diameters-aspect", ["table", "--workers", "1", "--diameters-mm", "1e-3"], ["--heights-mm", "H/D"]),
    ("table-mesh-larger-than-body", ["table", "--workers", "1", "--mesh-size-mm", "50"],
     ["--mesh-size-mm 50", "larger than the body"]),
    ("table-mesh-dof", ["table", "--workers", "1", "--mesh-size-mm", "0.01"], ["DOF", "--force"]),
    ("table-f-range-1e8", ["table", "--workers", "1", "--f-range-Hz", "0", "1000", "1e8"], ["--f-range-Hz", "100000"]),
    ("chain-f-range-1e8", ["chain", "--f-range-Hz", "100", "1000", "1e8"], ["--f-range-Hz", "100000"]),
    ("chain-f-list-1e5", ["chain", *_MANY_F], ["--f-Hz", "100000"]),
    ("complex-bands-f-huge", ["complex-bands", "--f-Hz", "1e300"], ["--f-Hz", "1e+09 Hz"]),
    ("complex-bands-f-range-hi-huge", ["complex-bands", "--f-range-Hz", "100", "1e300", "5"], ["--f-range-Hz", "HI"]),
    ("chain-f-huge", ["chain", "--beads", "3", "--f-Hz", "1e300"], ["--f-Hz", "1e+09 Hz"]),
    ("complex-bands-rigid-bad-height", ["complex-bands", "--height-mm", "-1", "--f-Hz", "1000"],
     ["--height-mm must be > 0"]),
    ("complex-bands-f-range-1e8", ["complex-bands", "--f-range-Hz", "100", "1000", "1e8"], ["--f-range-Hz"]),
]


def _refused(argv, out, capsys) -> str:
    t = time.perf_counter()
    code = main(argv)
    elapsed = time.perf_counter() - t
    _, err = capsys.readouterr()
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    assert elapsed < 5.0, f"refused only after {elapsed:.1f} s: work started first"
    assert not out.exists()
    return err


@pytest.mark.parametrize("argv, words", [c[1:] for c in REFUSED_UP_FRONT], ids=[c[0] for c in REFUSED_UP_FRONT])
def test_out_of_range_values_are_refused_before_any_work(argv, words, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("FEMGRAN_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "o"
    err = _refused(argv + ["--out", str(out)], out, capsys)
    assert all(w in err for w in words), err
    assert not (tmp_path / "cache").exists() or not any(p.is_file() for p in (tmp_path / "cache").rglob("*"))


def test_bounds_leave_the_paper_setup_and_its_variants_alone(capsys):
    """The defaults and ordinary values still run (p of a shell, a stiff substrate, a lossy chain)."""
    for argv in (["stiffness"], ["stiffness", "--p", "1.5"], ["stiffness", "--eta2", "1e6"],
                 ["dispersion", "--nk", "5", "--Kt-S-N-per-m", "1e9"],
                 ["chain", "--beads", "3", "--f-Hz", "1000", "--loss-factor", "1"],
                 ["stiffness", "--bead-diameter-mm", "0.001", "--F0-N", "1e-9", "--F-N", "2e-9"],
                 ["stiffness", "--bead-diameter-mm", "1000"]):
        assert main(argv + ["--json"]) == 0, capsys.readouterr().err
        capsys.readouterr()


# a scene's values: file, line and key in the one line, as every other scene error
_SCENE_EDITS = [
    ("magnet-height-1e9", ("height_mm = 42.94", "height_mm = 1e9"), ["magnets[0].height_mm", "H/D"]),
    ("magnet-diameter-1e-9", ("diameter_mm = 10.0", "diameter_mm = 1e-9"), ["magnets[0].height_mm", "H/D"]),
    ("bead-diameter-1e300", ("diameter_mm = 15.875", "diameter_mm = 1e300"), ["beads.diameter_mm", "1 um to 1 m"]),
    ("bead-diameter-1e-300", ("diameter_mm = 15.875", "diameter_mm = 1e-300"), ["beads.diameter_mm"]),
    ("bead-p-1e300", ("p = 2.5 ", "p = 1e300 "), ["beads.p", "thin shell"]),
    ("chain-loss-1e300", ("loss_factor = 0.01", "loss_factor = 1e300"), ["chain.loss_factor", "[0, 1]"]),
    ("map-aspect", ("[table]", "[map]\ndiameters_mm = [6.0, 8.0]\nheights_mm = [4.0, 1e9]\n\n[table]"),
     ["map.heights_mm", "H/D"]),
]


@pytest.mark.parametrize("edit, words", [c[1:] for c in _SCENE_EDITS], ids=[c[0] for c in _SCENE_EDITS])
def test_scene_values_out_of_range_name_file_line_and_key(edit, words, tmp_path, monkeypatch, capsys):
    from femgran.study.scene import default_scene_path

    monkeypatch.setenv("FEMGRAN_CACHE_DIR", str(tmp_path / "cache"))
    text = default_scene_path().read_text(encoding="utf-8")
    old, new = edit
    assert old in text
    scene = tmp_path / "s.toml"
    scene.write_text(text.replace(old, new, 1), encoding="utf-8")
    out = tmp_path / "o"
    err = _refused(["run", str(scene), "--out", str(out)], out, capsys)
    assert all(w in err for w in words), err
    assert re.search(rf"{re.escape(str(scene))}:\d+: key '", err), err  # file:line: key


def test_scene_table_geometries_get_the_aspect_check():
    from femgran.study.scene import SceneError, parse_scene

    text = ("[study]\ncompute = [\"substrate-table\"]\n[beads]\ndiameter_mm = 15.875\n[contacts]\n"
            "F0_N = 4.0\nF_N = 10.0\n[table]\ndiameters_mm = [10.0]\nheights_mm = [4.0, 400.0]\n")
    with pytest.raises(SceneError, match=r"t\.toml:\d+: key 'table\.heights_mm': 400 mm is 40 x"):
        parse_scene(text, source="t.toml")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
def test_out_where_nothing_can_be_created_is_refused_before_work(tmp_path, capsys):
    """/proc passes the permission bits for root but takes no folder: refused with the user's path, exit 2."""
    from femgran.cli import main

    code = main(["stiffness", "--out", "/proc/femgran-x"])
    err = capsys.readouterr().err
    assert code == 2 and "--out /proc/femgran-x" in err and ".stage-" not in err


def test_patch_radius_below_what_can_be_meshed_is_refused(capsys):
    from femgran.cli import main

    assert main(["compliance", "--definition", "patch", "--patch-radius-mm", "1e-9"]) == 2
    err = capsys.readouterr().err
    assert "--patch-radius-mm" in err and "D/1000" in err and len(err.strip().splitlines()) == 1
