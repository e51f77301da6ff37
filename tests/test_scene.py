"""Scenes: parsing, validation messages (file, line, key), the planner; rigid scenes end to end."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from femgran.cli import main
from femgran.study.scene import COMPUTE_ITEMS, SceneError, load_scene, parse_scene, scenes_dir

MINIMAL = """\
[study]
compute = ["dispersion"]
planes = ["sagittal"]

[beads]
diameter_mm = 15.875

[contacts]
F0_N = 4.0
F_N = 10.0
"""

WITH_MAGNET = MINIMAL.replace('compute = ["dispersion"]', 'compute = ["magnet-modes"]') + """
[[magnets]]
name = "tall"
diameter_mm = 10.0
height_mm = 42.94
"""


def test_shipped_scenes_parse():
    names = sorted(p.stem for p in scenes_dir().glob("*.toml"))
    assert {"paper", "rigid", "magnet-modes", "sweep"} <= set(names)
    paper = load_scene(scenes_dir() / "paper.toml")
    assert set(paper.study.compute) == set(COMPUTE_ITEMS)
    assert [m.name for m in paper.magnets] == ["tall", "short"]
    assert paper.magnets[0].height_mm == 42.94 and paper.study.measured_gap_edge_Hz == 1870.0
    assert not load_scene(scenes_dir() / "rigid.toml").uses_fem
    repo_scenes = Path(__file__).resolve().parents[1] / "scenes"
    if repo_scenes.exists():  # the repository's scenes/ is the package's folder
        assert sorted(p.name for p in repo_scenes.glob("*.toml")) == sorted(p.name for p in scenes_dir().glob("*.toml"))


def test_minimal_scene_defaults():
    s = parse_scene(MINIMAL)
    assert s.study.planes == ("sagittal",)
    assert s.study.f_range_Hz == (100.0, 15000.0)
    assert s.contacts.shear_model == "hertz" and s.magnets == ()
    assert s.beads.material.E == 200e9


@pytest.mark.parametrize("old, new, line, words", [
    # an unknown key
    ("F_N = 10.0", "F_N = 10.0\nfoo = 1", 11, ["contacts.foo", "unknown key"]),
    # an impossible value
    ("height_mm = 42.94", "height_mm = -4", 15, ["magnets[0].height_mm", "must be > 0", "-4"]),
    # a string where a number belongs
    ("diameter_mm = 15.875", 'diameter_mm = "ten"', 6, ["beads.diameter_mm", "must be a number", "str"]),
    # a key without its unit
    ("height_mm = 42.94", "height = 42.94", 15, ["magnets[0].height", "no unit", "height_mm"]),
    # a wrong type (list wanted)
    ('planes = ["sagittal"]', 'planes = "sagittal"', 3, ["study.planes", "list of strings"]),
    # an unknown compute item
    ('compute = ["magnet-modes"]', 'compute = ["modes"]', 2, ["study.compute", "unknown value 'modes'"]),
    # an integer wanted
    ("F_N = 10.0", "F_N = 10.0\n[chain]\nbeads = [5.5]", 12, ["chain.beads", "integers"]),
    # a mis-cased key is pointed at its right spelling
    ("F_N = 10.0", "F_N = 10.0\nlambda_UM = 3", 11, ["contacts.lambda_UM", "did you mean 'lambda_um'"]),
])
def test_scene_errors_name_key_and_line(old, new, line, words):
    text = WITH_MAGNET.replace(old, new, 1)
    assert text != WITH_MAGNET
    with pytest.raises(SceneError) as exc:
        parse_scene(text, source="s.toml")
    msg = str(exc.value)
    assert msg.startswith(f"s.toml:{line}:"), msg
    for w in words:
        assert w in msg, msg


def test_missing_tables():
    with pytest.raises(SceneError, match=r"missing table \[beads\]"):
        parse_scene(MINIMAL.replace("[beads]\ndiameter_mm = 15.875\n", ""))
    with pytest.raises(SceneError, match=r"missing table \[study\]"):
        parse_scene(MINIMAL.replace("[study]\n", "[mesh]\n").replace('compute = ["dispersion"]\n', "")
                    .replace('planes = ["sagittal"]\n', ""))
    with pytest.raises(SceneError, match=r"missing table \[\[magnets\]\].*magnet-modes"):
        parse_scene(MINIMAL.replace('["dispersion"]', '["magnet-modes"]'))
    with pytest.raises(SceneError, match=r"unknown table \[magnet\]"):
        parse_scene(MINIMAL + "\n[magnet]\nname = 'x'\n")
    with pytest.raises(SceneError, match="not valid TOML"):
        parse_scene("[study\n")
    with pytest.raises(SceneError, match="missing required key 'compute'"):
        parse_scene(MINIMAL.replace('compute = ["dispersion"]\n', ""))


def test_cross_checks():
    with pytest.raises(SceneError, match="drive 'z'.*horizontal"):
        parse_scene(MINIMAL.replace('["dispersion"]', '["chain-spectrum"]') + "[chain]\ndrive = 'z'\n")
    with pytest.raises(SceneError, match="Kt_S_N_per_m"):
        parse_scene(MINIMAL.replace("F_N = 10.0", "F_N = 10.0\nshear_model = 'value'"))
    with pytest.raises(SceneError, match="f_range_Hz.*LO < HI"):
        parse_scene(MINIMAL.replace('planes = ["sagittal"]', "f_range_Hz = [5000.0, 100.0]"))
    with pytest.raises(SceneError, match="hypothesis tests the sagittal"):
        parse_scene(WITH_MAGNET.replace('["magnet-modes"]', '["hypothesis"]').replace('["sagittal"]', '["horizontal"]'))
    two = WITH_MAGNET + '\n[[magnets]]\nname = "tall"\ndiameter_mm = 10.0\nheight_mm = 4.0\n'
    with pytest.raises(SceneError, match="two magnets are called 'tall'"):
        parse_scene(two)


@pytest.mark.parametrize("edit", [
    ("height_mm = 42.94", "height_mm = -4"), ("F_N = 10.0", "F_N = 10.0\nfoo = 1"),
    ("[beads]\ndiameter_mm = 15.875\n", ""), ("diameter_mm = 15.875", 'diameter_mm = "x"'),
])
def test_bad_scene_exits_2_and_writes_nothing(tmp_path, capsys, edit):
    scene = tmp_path / "bad.toml"
    scene.write_text(WITH_MAGNET.replace(*edit))
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.toml" in err
    assert not out.exists()
    assert not list(tmp_path.glob(".out.stage-*"))


def test_rigid_scene_runs_without_fem_imports(tmp_path):
    """A rigid-substrate, one-plane scene: no gmsh/scikit-fem/pyvista, only the sagittal plane solved."""
    code = f"""
import json, sys
import femgran.lattice.analysis as A
import femgran.lattice.bands as B
solved = []
orig = B._solve_block
def spy(b, *a, **k):
    solved.append(b.name)
    return orig(b, *a, **k)
B._solve_block = A._solve_block = spy
from femgran.cli import main
rc = main(["run", {str(scenes_dir() / 'rigid.toml')!r}, "--out", {str(tmp_path / 'out')!r}, "--json"])
heavy = sorted(m for m in sys.modules if m.split(".")[0] in ("gmsh", "skfem", "pyvista", "meshio", "vtk"))
print(json.dumps({{"rc": rc, "heavy": heavy, "solved": sorted(set(solved))}}))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    last = json.loads(r.stdout.strip().splitlines()[-1])
    assert last["rc"] == 0 and last["heavy"] == [] and last["solved"] == ["sagittal"]
    files = {p.name for p in (tmp_path / "out").iterdir()}
    assert {"report.md", "provenance.json", "stiffness.csv", "dispersion.csv", "dispersion.png",
            "complex_bands.csv", "complex_bands.png", "chain_spectra.csv", "chain_rigid.png"} <= files
    import csv

    with open(tmp_path / "out" / "dispersion.csv") as fh:
        planes = {row["plane"] for row in csv.DictReader(fh)}
    assert planes == {"sagittal"}
    with open(tmp_path / "out" / "chain_spectra.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["beads"] for r in rows} == {"5", "15"} and all(r["v_z"] == "" for r in rows)
    prov = json.loads((tmp_path / "out" / "provenance.json").read_text())
    assert prov["plan"]["fem_jobs"] == [] and prov["command"] == "run"


def test_dry_run_prints_plan_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(scenes_dir() / "rigid.toml"), "--dry-run", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "finite elements: none" in text and "rigid-substrate dispersion, sagittal" in text
    assert not out.exists()


def test_plan_cutoff_and_items(tmp_path):
    from femgran._cache import ResultCache
    from femgran.study import plan_scene

    s = parse_scene(WITH_MAGNET.replace('["magnet-modes"]', '["coupled-dispersion"]'))
    plan = plan_scene(s, ResultCache(tmp_path))
    # coupled dispersion: modes up to 2.5 x max(f range top, top of the rigid chain's bands)
    assert plan.f_cutoff_Hz == pytest.approx(2.5 * 15000.0)
    assert [j.role for j in plan.fem_jobs] == ["magnet"] and plan.fem_jobs[0].reduce
    assert not plan.fem_jobs[0].cached
    s2 = parse_scene(WITH_MAGNET.replace('planes = ["sagittal"]', 'f_range_Hz = [100.0, 2000.0]'))
    plan2 = plan_scene(s2, ResultCache(tmp_path))
    assert plan2.f_cutoff_Hz == pytest.approx(5000.0)
    assert sorted(j.role for j in plan2.fem_jobs) == ["error", "magnet"]
    # the key depends on what defines the solution: another cut-off, another entry
    assert plan2.fem_jobs[0].key != plan.fem_jobs[0].key


@pytest.mark.parametrize("old, new, words", [
    ("beads = [5, 15]", "beads = [5, 1000000]", ["chain.beads", "at most 200"]),
    ('name = "tall"', 'name = "' + "m" * 300 + '"', ["magnets[0].name", "1 to 64"]),
])
def test_scene_sizes_bounded_before_work(old, new, words):
    text = (scenes_dir() / "paper.toml").read_text()
    assert old in text
    with pytest.raises(SceneError) as e:
        parse_scene(text.replace(old, new, 1))
    assert all(w in str(e.value) for w in words)


HYP = """\
[study]
compute = ["hypothesis"]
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
sweep_height = "calibrated"
[[magnets]]
name = "short"
diameter_mm = 10.0
height_mm = 4.0
"""


def test_hypothesis_scene_defaults_to_the_papers_observables():
    from femgran import paper

    s = parse_scene(HYP)
    kinds = {o.kind: o for o in s.observed}
    assert set(kinds) == {"gap_edge", "dip", "gap_count", "weaker_than_hertz"}
    assert kinds["gap_edge"].value_Hz == paper.MEASURED_GAP_EDGE_HZ and kinds["gap_edge"].beads == (5,)
    assert kinds["dip"].beads == (5, 15) and kinds["gap_count"].count == 3
    assert s.hypotheses.diameters_mm[0] == 6.0 and s.magnets[0].sweep_height == "calibrated"


def test_observed_and_hypotheses_tables_are_read_and_checked():
    s = parse_scene(HYP + """
[[observed]]
name = "edge"
kind = "gap_edge"
value_Hz = 1900.0
beads = [15]
tolerance = 0.05
[[observed]]
name = "gaps"
kind = "gap_count"
count = 2
bounds_Hz = [0.0, 1900.0, 4500.0, 5000.0]
[hypotheses]
diameters_mm = [8.0, 12.0]
supports = ["clamped"]
""")
    assert [o.name for o in s.observed] == ["edge", "gaps"]
    assert s.observed[1].bounds_Hz == ((0.0, 1900.0), (4500.0, 5000.0))
    assert s.hypotheses.diameters_mm == (8.0, 12.0) and s.hypotheses.supports == ("clamped",)
    bad = [
        ("[[observed]]\nname = 'e'\nkind = 'edge'\nvalue_Hz = 1.0\n", "observed[0].kind"),
        ("[[observed]]\nname = 'e'\nkind = 'gap_edge'\n", "value_Hz"),
        ("[[observed]]\nname = 'e'\nkind = 'dip'\nvalue_Hz = 4570.0\nmagnet = 'x'\n", "'x'"),
        ("[[observed]]\nname = 'd'\nkind = 'dip'\nvalue_Hz = 4570.0\n", "gap_edge"),
        ("[[observed]]\nname = 'g'\nkind = 'gap_count'\ncount = 2\nbounds_Hz = [1.0, 2.0]\n"
         "[[observed]]\nname = 'e'\nkind = 'gap_edge'\nvalue_Hz = 1.0\n", "bounds_Hz"),
        ("[hypotheses]\ndiameters_mm = [12.0, 8.0]\n", "diameters_mm"),
        ("[hypotheses]\nlambda_range_um = [5.0, 1.0]\n", "lambda_range_um"),
        ("[hypotheses]\nmagnet_loss = 0.1\n", "magnet_loss"),
    ]
    for extra, words in bad:
        with pytest.raises(SceneError, match=words.replace("[", r"\[").replace("]", r"\]")):
            parse_scene(HYP + extra)
    with pytest.raises(SceneError, match="sweep_height"):
        parse_scene(HYP.replace('paper_f_flex1_Hz = 3400.0\n', ''))
