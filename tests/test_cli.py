"""The command line, in-process (main(argv)) and once as a real console script."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from femgran.cli import main


def run_json(capsys, argv):
    code = main(argv + ["--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def test_stiffness_json_keys(capsys):
    r = run_json(capsys, ["stiffness"])
    assert set(r) == {"K_N", "K_S", "K_T", "Kt_N", "Kt_S", "Kt_T", "eta1", "eta2", "eta3", "eta4",
                      "eta5", "p", "f0_Hz", "mass_kg"}
    assert f"{r['Kt_S']:.3g}" == "1.38e+07"


def test_stiffness_options_override(capsys):
    r = run_json(capsys, ["stiffness", "--shear-model", "rough", "--lambda-um", "3"])
    assert r["Kt_S"] == pytest.approx(10 / 3e-6)
    r = run_json(capsys, ["stiffness", "--eta2", "0.72"])
    assert r["eta2"] == pytest.approx(0.72)
    r = run_json(capsys, ["stiffness", "--F0-N", "8", "--bead-E-GPa", "210", "--p", "2"])
    base = run_json(capsys, ["stiffness"])
    assert r["K_N"] == pytest.approx(base["K_N"] * 2 ** (1 / 3) * (210 / 200) ** (2 / 3))
    assert r["p"] == 2.0


def test_dispersion_json_layout(capsys):
    r = run_json(capsys, ["dispersion", "--Kt-S-N-per-m", "2.36e6", "--nk", "51"])
    assert set(r) == {"f0_Hz", "planes"}
    assert set(r["planes"]) == {"sagittal", "horizontal"}
    sag = r["planes"]["sagittal"]
    assert set(sag) == {"k_pi_over_a", "f_Hz", "gaps_Hz", "zgv"}
    assert len(sag["k_pi_over_a"]) == 51 and len(sag["f_Hz"]) == 3 and len(sag["f_Hz"][0]) == 51
    assert sag["gaps_Hz"][0][1] == pytest.approx(1870, abs=15)
    assert any(0.37 <= z["k_pi_over_a"] <= 0.41 for z in sag["zgv"])
    assert set(sag["zgv"][0]) == {"band", "k_pi_over_a", "f_Hz"}


def test_dispersion_one_plane(capsys):
    r = run_json(capsys, ["dispersion", "--plane", "horizontal", "--nk", "11"])
    assert list(r["planes"]) == ["horizontal"]


def test_fit_shear_json(capsys):
    r = run_json(capsys, ["fit-shear", "--gap-edge-Hz", "1870"])
    assert set(r) == {"Kt_S", "eta2", "gap_edge_Hz"}
    assert r["Kt_S"] == pytest.approx(2.36e6, rel=0.01)
    assert r["gap_edge_Hz"] == pytest.approx(1870, rel=1e-9)


def test_dispersion_out_writes_csv_png_provenance(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["dispersion", "--nk", "41", "--out", str(out)]) == 0
    capsys.readouterr()
    names = sorted(p.name for p in out.iterdir())
    assert names == ["dispersion.csv", "dispersion.png", "provenance.json"]
    lines = (out / "dispersion.csv").read_text().splitlines()
    assert lines[0].startswith("plane,band,k_pi_over_a")
    assert len(lines) == 1 + 2 * 3 * 41
    png = (out / "dispersion.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["command"] == "dispersion" and prov["inputs"]["nk"] == 41


@pytest.mark.parametrize("argv, word", [
    (["stiffness", "--F0-N", "-4"], "F0"),
    (["stiffness", "--bead-nu", "0.5"], "nu"),
    (["stiffness", "--F-N", "nan"], "F-N"),
    (["dispersion", "--nk", "2"], "nk"),
    (["fit-shear", "--gap-edge-Hz", "9000"], "cannot be reached"),
    (["stiffness", "--eta2", "1", "--Kt-S-N-per-m", "1e6"], "not both"),
    (["stiffness", "--shear-model", "smooth"], "shear-model"),
    (["dispersion", "--nk", "ten"], "nk"),
])
def test_bad_input_exit_2_one_line(tmp_path, capsys, argv, word):
    out = tmp_path / "o"
    assert main(argv + ["--out", str(out)]) == 2
    o, e = capsys.readouterr()
    assert o == ""
    assert len(e.strip().splitlines()) == 1 and word in e and "Traceback" not in e
    assert not out.exists()  # nothing half-written


def _console_script():
    exe = Path(sys.executable).parent / "femgran"
    return str(exe) if exe.exists() else shutil.which("femgran")


@pytest.mark.skipif(_console_script() is None, reason="console script not installed (pip install .)")
def test_console_script_runs():
    exe = _console_script()
    p = subprocess.run([exe, "fit-shear", "--json"], capture_output=True, text=True, check=True)
    assert json.loads(p.stdout)["Kt_S"] == pytest.approx(2.36e6, rel=0.01)
    p = subprocess.run([exe, "stiffness", "--F0-N", "-1"], capture_output=True, text=True)
    assert p.returncode == 2 and "Traceback" not in p.stderr and len(p.stderr.splitlines()) == 1


def test_module_entry_point():
    p = subprocess.run([sys.executable, "-m", "femgran", "--version"], capture_output=True, text=True, check=True)
    assert p.stdout.startswith("femgran ")


def test_import_is_light():
    code = ("import sys, femgran, femgran.cli, femgran.lattice; "
            "heavy = [m for m in ('gmsh', 'pyvista', 'matplotlib', 'skfem', 'meshio', 'vtk') if m in sys.modules]; "
            "print(','.join(heavy))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                       env=dict(os.environ))
    assert p.stdout.strip() == ""


@pytest.mark.gmsh
def test_modes_json_contract(capsys):
    r = run_json(capsys, ["modes", "--height-mm", "20", "--mesh-size-mm", "4", "--n", "4"])
    assert {"modes", "ndof", "mesh", "timings_s"} <= set(r)
    assert set(r["mesh"]) >= {"nodes", "elements", "order", "size_mm"}
    assert set(r["timings_s"]) == {"mesh", "assemble", "solve"}
    f = [m["f_Hz"] for m in r["modes"]]
    assert f == sorted(f) and all({"f_Hz", "kind", "residual"} <= set(m) for m in r["modes"])
    assert r["modes"][0]["kind"] == "flexural" and "assumption" in r["note"]
    assert 0 < r["f_flex1_error_estimate_rel"] < 1e-2


@pytest.mark.gmsh
def test_modes_out_writes_vtu_png_csv(tmp_path, capsys):
    out = tmp_path / "modes"
    assert main(["modes", "--height-mm", "20", "--mesh-size-mm", "4", "--n", "2", "--no-error-estimate",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    names = sorted(p.name for p in out.iterdir())
    assert names == ["mode_00.png", "mode_00.vtu", "mode_01.png", "mode_01.vtu", "modes.csv", "provenance.json"]


@pytest.mark.parametrize("argv, word", [
    (["modes", "--height-mm", "-4"], "height"),
    (["modes", "--height-mm", "0"], "height"),
    (["modes", "--mesh-size-mm", "100"], "larger than the body"),
    (["modes", "--support", "glue", "--glue-thickness-um", "50000"], "glue"),
    (["modes", "--nu", "0.5"], "nu"),
    (["modes", "--n", "0"], "--n"),
    (["calibrate", "--target-f-Hz", "-1"], "target"),
    # refused before any mesh is made (the hostile sweep found these computed first)
    (["modes", "--n", "1000000"], "--n"),
    (["modes", "--height-mm", "4", "--mesh-size-mm", "3", "--n", "900"], "DOF"),
    (["calibrate", "--mesh-size-mm", "1e-4"], "DOF"),
    (["convergence", "--factors", "1e-3"], "DOF"),
    (["force-table", "--diameters-mm", "10", "--heights-mm", "4", "--level", "1e6"], "--level"),
])
def test_magnet_bad_input_exit_2(tmp_path, capsys, argv, word):
    out = tmp_path / "o"
    assert main(argv + ["--out", str(out)]) == 2
    o, e = capsys.readouterr()
    assert len(e.strip().splitlines()) == 1 and word in e and "Traceback" not in e
    assert not out.exists() and not list(tmp_path.glob(".o.stage-*"))


def test_failed_computation_exit_1_names_it(tmp_path, capsys, monkeypatch):
    """DESIGN §9: a computation that fails on valid input exits 1 (not 2), one line, no partial output."""
    import femgran.lattice as lattice  # the command imports analyse_dispersion from here when it runs
    from femgran.errors import UnstableCellError

    def unstable(*a, **k):
        raise UnstableCellError("the cell is unstable in block 'sagittal': omega^2 = -1 omega_ref^2 < 0")

    monkeypatch.setattr(lattice, "analyse_dispersion", unstable)
    out = tmp_path / "o"
    assert main(["dispersion", "--nk", "11", "--out", str(out)]) == 1
    e = capsys.readouterr().err
    assert e.strip().splitlines() == ["femgran: failed: the cell is unstable in block 'sagittal': "
                                      "omega^2 = -1 omega_ref^2 < 0"]
    assert not out.exists()
    # the same command with bad input is still exit 2
    assert main(["dispersion", "--nk", "2"]) == 2


def test_out_folder_checked_before_work(tmp_path, capsys, monkeypatch):
    """--out that is a file, under a file, '' or somebody's folder: exit 2 naming it, before any work."""
    import femgran.lattice as lattice

    def no_work(*a, **k):
        raise AssertionError("work started before --out was checked")

    monkeypatch.setattr(lattice, "analyse_dispersion", no_work)
    a_file = tmp_path / "f.txt"
    a_file.write_text("x")
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "notes.txt").write_text("mine")
    for out, word in ((a_file, "is a file"), (a_file / "sub", "which is a file"), ("", "must name"),
                      (theirs, "did not write")):
        assert main(["dispersion", "--nk", "11", "--out", str(out)]) == 2
        e = capsys.readouterr().err
        assert len(e.strip().splitlines()) == 1 and word in e and ".stage-" not in e, e
    assert (theirs / "notes.txt").read_text() == "mine" and sorted(p.name for p in theirs.iterdir()) == ["notes.txt"]


def test_out_folder_whole_with_manifest_replaced_not_merged(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["dispersion", "--nk", "11", "--out", str(out)]) == 0
    first = json.loads((out / "provenance.json").read_text())["files"]
    assert first == sorted(p.name for p in out.iterdir())
    # a second, different command into the same folder: only its own files remain (no stale ones)
    assert main(["stiffness", "--out", str(out)]) == 0
    capsys.readouterr()
    names = sorted(p.name for p in out.iterdir())
    assert names == ["provenance.json", "stiffness.csv"]
    assert json.loads((out / "provenance.json").read_text())["files"] == names
    assert not list(tmp_path.glob(".o.*"))  # no staging or replaced folder left


def test_output_files_honour_the_umask(tmp_path, capsys):
    old = os.umask(0o022)
    try:
        assert main(["stiffness", "--out", str(tmp_path / "o")]) == 0
    finally:
        os.umask(old)
    assert oct((tmp_path / "o" / "stiffness.csv").stat().st_mode & 0o777) == oct(0o644)
    assert oct((tmp_path / "o").stat().st_mode & 0o777) == oct(0o755)


def test_failure_mid_write_leaves_the_earlier_folder_intact(tmp_path, capsys, monkeypatch):
    import femgran.cli.lattice as cli_lattice

    out = tmp_path / "o"
    assert main(["stiffness", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(cli_lattice, "save_figure", broken)  # after dispersion.csv is written
    assert main(["dispersion", "--nk", "11", "--out", str(out)]) == 1
    assert "disk full" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not list(tmp_path.glob(".o.*"))


@pytest.mark.parametrize("argv, words", [
    (["modes", "--height-mm", "-1"], ["--height-mm must be > 0, got -1"]),  # in the user's unit
    (["modes", "--height-mm", "1e9"], ["--height-mm", "H/D"]),
    (["modes", "--height-mm", "4", "--mesh-size-mm", "1e-4"], ["DOF", "--force"]),
    (["calibrate", "--target-f-Hz", "1e12"], ["calibrates between"]),
    (["calibrate", "--target-f-Hz", "1"], ["calibrates between"]),
    (["compliance", "--definition", "patch", "--patch-radius-mm", "100"], ["--patch-radius-mm", "D/2 = 5 mm"]),
    (["complex-bands", "--f-range-Hz", "100", "1000", "100000000"], ["--f-range-Hz", "<= 100000 frequencies"]),
    (["dispersion", "--nk", "10000000"], ["--nk", "GB", "--force"]),
    (["chain", "--beads", "1000000"], ["--beads", "--force"]),
    (["fit-shear", "--Kt-S-N-per-m", "1e6"], ["--Kt-S-N-per-m", "not an input"]),
    (["coupled", "--n-modes", "0"], ["--n-modes must be >= 1"]),
    (["coupled", "--magnet-E-GPa", "100", "--E-GPa", "200"], ["same magnet"]),
    (["table", "--scheduler-timeout-s", "-1"], ["--scheduler-timeout-s must be > 0"]),
])
def test_hostile_inputs_exit_2_in_the_users_words(tmp_path, capsys, argv, words):
    """Each refused before any work (these would take minutes, or terabytes, otherwise)."""
    assert main(argv + ["--out", str(tmp_path / "o")]) == 2
    e = capsys.readouterr().err
    assert len(e.strip().splitlines()) == 1 and all(w in e for w in words), e
    assert not (tmp_path / "o").exists()


def _every_option():
    """(command, action) for every option of every subcommand."""
    import argparse

    from femgran.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        for a in p._actions:
            if not isinstance(a, argparse._HelpAction):
                yield name, a


def test_every_option_has_help_with_its_default():
    """Issue 23: an option without help, or with a default its help does not show, fails here."""
    import argparse

    missing, no_default = [], []
    for name, a in _every_option():
        flag = a.option_strings[0] if a.option_strings else a.dest
        if not a.help or a.help == argparse.SUPPRESS:
            missing.append(f"{name} {flag}")
        elif (a.default not in (None, False, True, argparse.SUPPRESS, [])
              and "%(default)" not in a.help and "default" not in a.help):
            no_default.append(f"{name} {flag}")
    assert not missing, f"options without help: {missing}"
    assert not no_default, f"options whose help hides the default: {no_default}"


def test_top_level_help_is_plain_text(capsys):
    from femgran.cli import main

    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "``" not in out and ":func:" not in out and ":mod:" not in out
    assert "--json" in out


@pytest.mark.parametrize("command", ["table", "force-table"])
def test_help_says_out_is_required(command, capsys):
    from femgran.cli import main

    with pytest.raises(SystemExit):
        main(["--help"])
    top = " ".join(capsys.readouterr().out.split())
    with pytest.raises(SystemExit):
        main([command, "--help"])
    own = " ".join(capsys.readouterr().out.split())
    assert "needs --out DIR" in own and "needs --out DIR" in top


def test_command_groups_match_what_the_modules_register():
    """cli.COMMAND_GROUPS (which module a command's parser lives in) is what each module registers."""
    import argparse

    from femgran.cli import COMMAND_GROUPS, build_parser

    for group, commands in COMMAND_GROUPS.items():
        parser = build_parser((group,))
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        assert set(sub.choices) == set(commands), group


@pytest.mark.parametrize("argv, absent", [
    (["--version"], ("scipy.sparse", "scipy.optimize", "femgran.lattice.analysis", "femgran.fem.elasticity")),
    (["stiffness", "--json"], ("scipy.optimize", "scipy.sparse", "femgran.fem.elasticity", "femgran.study",
                               "femgran.coupling", "femgran.report.markdown")),
    (["dispersion", "--nk", "5", "--json"], ("femgran.fem.elasticity", "femgran.study", "femgran.coupling")),
])
def test_light_commands_do_not_import_heavy_modules(argv, absent):
    """Issue 22: a lattice command imports neither the FEM (scikit-fem, gmsh, meshio) nor the plotting stack."""
    import subprocess
    import sys

    heavy = ("gmsh", "skfem", "meshio", "matplotlib", "pyvista", "magpylib", "pypardiso") + absent
    code = ("import sys, contextlib, io\nfrom femgran.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    try:\n        main({argv!r})\n    except SystemExit:\n        pass\n"
            f"print(sorted(m for m in sys.modules if m.split('.')[0] in {heavy!r} or m.startswith({heavy!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", f"{argv} imported {out.stdout.strip()}"
