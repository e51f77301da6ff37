"""Issue 19: no code runs from a user's file, no user file is deleted, no input hangs the machine.

Each case drives ``femgran.cli.main`` in-process and asserts the contract: exit 2 for bad
input (1 for a failed computation), one stderr line naming the option or file, no
traceback, nothing created, nothing that was there changed or removed.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from femgran.cli import main

ROOT = Path(__file__).resolve().parents[1]
TALL_VTU = ROOT / "meshes" / "tall_D10mm_H42.94mm.vtu"


def _snapshot(root: Path) -> dict:
    """Every path under ``root`` with its bytes (files) or None (folders, links)."""
    out = {}
    for p in sorted(root.rglob("*")):
        out[str(p.relative_to(root))] = p.read_bytes() if p.is_file() and not p.is_symlink() else None
    return out


def _refused(argv, capsys, code=2) -> str:
    rc = main(argv)
    _, err = capsys.readouterr()
    assert rc == code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# ----------------------------------------------------------------------------- security: mesh files never run scripts

SCRIPTS = {
    "system.msh": 'System "echo pwned > {marker}";\n',
    "exit.msh": "Exit;\n",
    "include.msh": 'Include "system.msh";\n',
    "merge.msh": 'Merge "other.geo";\n',
    "leading-blank.msh": '\n\nSystem "echo pwned > {marker}";\n$MeshFormat\n',
    "geo-as.vtu": 'System "echo pwned > {marker}";\n',
    "geo-as.mesh": 'System "echo pwned > {marker}";\n',
    "comment-first.msh": '$Comments\nSystem "echo pwned > {marker}";\n$EndComments\n',
}


@pytest.mark.parametrize("command", ["modes", "compliance"])
@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_a_mesh_file_never_runs_a_gmsh_script(name, command, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "pwned"
    for n, text in SCRIPTS.items():
        (tmp_path / n).write_text(text.format(marker=marker))
    (tmp_path / "other.geo").write_text(f'System "echo pwned > {marker}";\n')
    before = _snapshot(tmp_path)
    argv = [command, "--mesh", name] + (["--interface", "1", "--fix", "2:xyz"] if command == "compliance" else [])
    line = _refused(argv, capsys)
    assert name in line
    assert not marker.exists(), "the file was run as a script"
    assert _snapshot(tmp_path) == before


def test_a_real_gmsh_mesh_is_still_read(tmp_path):
    """The header check lets gmsh's own files through (written by gmsh, format 4.1 and 2.2)."""
    import gmsh

    from femgran.fem import read_mesh

    for version in (4.1, 2.2):
        path = tmp_path / f"box{version}.msh"
        gmsh.initialize(readConfigFiles=False, interruptible=False)
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
            gmsh.model.occ.synchronize()
            gmsh.model.addPhysicalGroup(3, [1], name="steel")
            gmsh.option.setNumber("Mesh.MeshSizeMax", 0.5)
            gmsh.model.mesh.generate(3)
            gmsh.option.setNumber("Mesh.MshFileVersion", version)
            gmsh.write(str(path))
        finally:
            gmsh.finalize()
        mesh = read_mesh(path)
        assert list(mesh.volumes) == ["steel"]
        # the unit cube's volume from its tetrahedra, to round-off
        p, t = mesh.points, mesh.tets
        a, b, c, d = (p[t[:, i]] for i in range(4))
        import numpy as np
        vol = np.abs(np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a)).sum() / 6
        assert vol == pytest.approx(1.0, rel=1e-9)


# ----------------------------------------------------------------------------- hangs and unbounded reads


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "folder"])
def test_a_mesh_that_is_not_a_regular_file_is_refused_without_reading(kind, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    path = {"fifo": tmp_path / "pipe.msh", "dev-zero": Path("/dev/zero"), "folder": tmp_path / "dir.vtu"}[kind]
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "folder":
        path.mkdir()
    line = _refused(["modes", "--mesh", str(path)], capsys)
    assert "regular file" in line


# ----------------------------------------------------------------------------- a worker that dies
# Run in a subprocess of their own: the job SIGKILLs the process it runs in, and whatever happens to the
# pool then happens far from the pytest worker.

_DYING_JOB = """
import os, signal, sys
from pathlib import Path


def square_or_die(x, marker_dir):
    # x**2; dies by SIGKILL on x == 3 (only the first time when marker_dir is given)
    if x == 3:
        if marker_dir is None:
            os.kill(os.getpid(), signal.SIGKILL)
        marker = Path(marker_dir) / "died-once"
        if not marker.exists():
            marker.write_text("")
            os.kill(os.getpid(), signal.SIGKILL)
    return x * x


if __name__ == "__main__":
    from femgran._parallel import run_on_processes
    from femgran.errors import ComputationError

    got = {}
    marker = None if sys.argv[1] == "none" else sys.argv[1]
    try:
        run_on_processes(square_or_die, [(x, marker) for x in range(6)], 2, got.__setitem__,
                         names=[f"magnet {x}" for x in range(6)])
        print("ok", sorted(got.items()))
    except ComputationError as exc:
        print("failed", exc, sorted(got))
"""


def _dying_pool(tmp_path, marker) -> str:
    import subprocess
    import sys

    script = tmp_path / "dying_job.py"
    script.write_text(_DYING_JOB)
    out = subprocess.run([sys.executable, str(script), marker], capture_output=True, text=True, timeout=240,
                         cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.strip()


def test_a_killed_worker_is_retried_once(tmp_path):
    out = _dying_pool(tmp_path, str(tmp_path))
    assert out == "ok " + str([(x, x * x) for x in range(6)]), out


def test_a_worker_that_dies_twice_fails_the_job_by_name(tmp_path):
    import ast

    out = _dying_pool(tmp_path, "none")
    assert out.startswith("failed a worker process died twice") and "magnet 3" in out, out
    solved = ast.literal_eval(out[out.rindex("["):])  # the calls that finished were handed over
    assert 3 not in solved and len(solved) >= 1


def test_spawned_workers_run_one_thread_each(monkeypatch):
    """run_on_processes' workers see one BLAS/OpenMP/MKL thread each whatever the parent has: the pool spawns
    them on submit, and workers started with the parent's counts (2 workers x 2 MKL threads on 2 cores) made
    every FEM solve of the study about 3x slower."""
    from femgran import _parallel

    for var in _parallel.THREAD_VARS:
        monkeypatch.setenv(var, "2")
    got = {}
    _parallel.run_on_processes(os.getenv, [(v,) for v in _parallel.THREAD_VARS] * 2, 2, got.__setitem__)
    assert sorted(got.values()) == ["1"] * (2 * len(_parallel.THREAD_VARS))
    assert all(os.environ[v] == "2" for v in _parallel.THREAD_VARS)  # the parent's own are put back


def test_forked_map_equals_the_serial_one_and_runs_in_children(monkeypatch):
    """map_forked: the children inherit a closure over data that does not pickle; the results come back in
    order; with a fork-unsafe module loaded (gmsh, MKL through pypardiso) everything runs in this process."""
    import os
    import threading

    from femgran import _parallel

    lock = threading.Lock()  # a closure over an object that cannot be pickled

    def work(i):
        with lock:
            return i * i, os.getpid()

    monkeypatch.setattr(_parallel, "_FORK_UNSAFE", ())
    forked = _parallel.map_forked(work, 8, workers=2)
    assert [r for r, _ in forked] == [i * i for i in range(8)]
    assert os.getpid() not in {pid for _, pid in forked}
    monkeypatch.setattr(_parallel, "_FORK_UNSAFE", ("os",))  # "loaded": always
    assert not _parallel.fork_is_safe()
    here = _parallel.map_forked(work, 3, workers=2)
    assert here == [(i * i, os.getpid()) for i in range(3)]
    # gmsh: unsafe while initialised only
    import gmsh

    monkeypatch.setattr(_parallel, "_FORK_UNSAFE", ())
    assert _parallel.fork_is_safe() == (not gmsh.isInitialized())
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        assert not _parallel.fork_is_safe()
    finally:
        gmsh.finalize()
    assert _parallel.fork_is_safe()


class _Unbuildable(Exception):
    """Pickles, but does not rebuild from its args (its __init__ wants two)."""

    def __init__(self, a, b):
        super().__init__(f"{a} {b}")


def test_start_forked_returns_the_childs_value_and_its_failure(monkeypatch):
    """start_forked: fn() runs in a forked child (another pid) while this process goes on; its value comes
    back with the child's own time, an exception in the child is raised here, a child that dies is named;
    where forking is unsafe fn runs here at once."""
    import os
    import threading

    from femgran import _parallel
    from femgran.errors import ComputationError

    monkeypatch.setattr(_parallel, "_FORK_UNSAFE", ())
    lock = threading.Lock()  # the closure does not pickle: it is inherited, not sent

    def work():
        with lock:
            return os.getpid(), [i * i for i in range(5)]

    with _parallel.start_forked(work) as call:
        mine = os.getpid()  # this process goes on meanwhile
        (pid, squares), seconds = call.result()
    assert pid != mine and squares == [0, 1, 4, 9, 16] and seconds >= 0

    def fails():
        raise ValueError("bad input in the child")

    call = _parallel.start_forked(fails)
    call._proc.join()
    with pytest.raises(ValueError, match="bad input in the child"):
        call.check()  # finished: its failure raises at the first check
    with pytest.raises(ValueError, match="bad input in the child") as err:
        _parallel.start_forked(fails).result()
    assert "in fails" in str(err.value.__cause__)  # the child's traceback, as the cause

    def fails_oddly():
        raise _Unbuildable("odd", "failure")

    # whichever way it comes back (rebuilt, or said in words where it does not rebuild), it is the child's
    # failure, not an unrelated error of the pipe
    with pytest.raises(Exception, match="odd failure"):
        _parallel.start_forked(fails_oddly).result()
    with pytest.raises(ComputationError, match="died \\(exit code 3\\)"):
        _parallel.start_forked(lambda: os._exit(3)).result()
    # a call nobody waits for: its child is killed when the call goes (else the interpreter's exit waits on it)
    import numpy as np

    left = _parallel.start_forked(lambda: np.ones(200_000))  # a result larger than the pipe holds
    proc = left._proc
    del left
    assert not proc.is_alive()
    monkeypatch.setattr(_parallel, "_FORK_UNSAFE", ("os",))  # "loaded": always unsafe
    (pid, _), _ = _parallel.start_forked(work).result()
    assert pid == mine


# ----------------------------------------------------------------------------- data loss: --out


def _stiffness(out, *extra):
    return main(["stiffness", "--out", str(out), *extra])


def test_a_users_file_in_an_earlier_output_is_kept(tmp_path, capsys):
    out = tmp_path / "o"
    assert _stiffness(out) == 0
    (out / "notes.txt").write_text("my notes")
    assert _stiffness(out, "--F0-N", "5") == 0
    assert (out / "notes.txt").read_text() == "my notes"
    prov = json.loads((out / "provenance.json").read_text())
    assert "notes.txt" not in prov["files"] and set(prov["sha256"]) == set(prov["files"]) - {"provenance.json"}
    assert prov["inputs"]["F0_N"] == 5.0  # the second run's output, not the first's
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no stage or old folder left


def test_a_forged_manifest_does_not_get_a_file_deleted(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "thesis.tex").write_text("years of work")
    (out / "provenance.json").write_text(json.dumps({"femgran_version": "0.1.0", "files": []}))
    before = _snapshot(tmp_path)
    line = _refused(["stiffness", "--out", str(out)], capsys)
    assert str(out) in line and "--force" in line
    assert _snapshot(tmp_path) == before
    assert _stiffness(out, "--force") == 0  # written beside it
    assert (out / "thesis.tex").read_text() == "years of work" and (out / "stiffness.csv").is_file()


def test_a_changed_femgran_file_is_not_replaced_without_force(tmp_path, capsys):
    out = tmp_path / "o"
    assert _stiffness(out) == 0
    (out / "stiffness.csv").write_text("edited by hand")
    before = _snapshot(tmp_path)
    line = _refused(["stiffness", "--out", str(out)], capsys)
    assert "stiffness.csv" in line and "changed" in line
    assert _snapshot(tmp_path) == before


def test_out_through_a_symlink_writes_the_target_and_leaves_nothing_behind(tmp_path, capsys):
    target, link = tmp_path / "real", tmp_path / "lnk"
    assert _stiffness(target) == 0
    link.symlink_to(target)
    assert _stiffness(link, "--F0-N", "5") == 0
    assert link.is_symlink() and (target / "stiffness.csv").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lnk", "real"]


@pytest.mark.parametrize("argv", [["stiffness", "--F0-N", "-1"], ["dispersion", "--nk", "1"]])
def test_a_failed_run_creates_no_parent_folder(argv, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _refused(argv + ["--out", "x/y/z"], capsys)
    assert list(tmp_path.iterdir()) == []


def test_a_failed_computation_creates_no_parent_folder(tmp_path, monkeypatch, capsys):
    """The stage lives in the nearest existing folder, so even a run that fails after its checks leaves none."""
    import femgran.cli.lattice as cli_lattice
    from femgran.errors import ComputationError

    def boom(args):
        raise ComputationError("planted failure")

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(cli_lattice, "cmd_stiffness", boom)  # register() reads it when the parser is built
    _refused(["stiffness", "--out", "a/b/c"], capsys, code=1)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("make", ["dangling", "loop", "long-name", "long-path", "newline"])
def test_bad_out_paths_are_one_line_and_before_any_work(make, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    if make == "dangling":
        Path("d").symlink_to("nowhere")
        out = "d"
    elif make == "loop":
        Path("l").symlink_to("l")
        out = "l"
    elif make == "long-name":
        out = "a" * 250
    elif make == "long-path":
        out = "a/" * 2100
    else:
        out = "a\nb"
    before = _snapshot(tmp_path)
    argv = ["stiffness", "--out", out] + (["--F0-N", "-1"] if make == "newline" else [])
    _refused(argv, capsys)
    assert _snapshot(tmp_path) == before


# ----------------------------------------------------------------------------- scene data files

SCENE = """
[study]
compute = ["hypothesis"]
[beads]
diameter_mm = 15.875
[contacts]
F0_N = 4.0
F_N = 10.0
[[magnets]]
name = "tall"
diameter_mm = 10
height_mm = 42.94
[[observed]]
kind = "spectrum"
magnet = "tall"
beads = [5]
file = "{file}"
"""


@pytest.mark.parametrize("file", ["../../../../etc/passwd", "/etc/shadow", "/etc/passwd", "link.csv"])
def test_a_scene_reads_data_only_from_its_folder(file, tmp_path, capsys):
    from femgran.study import SceneError, load_scene

    scene_dir = tmp_path / "scene"
    scene_dir.mkdir()
    (scene_dir / "link.csv").symlink_to("/etc/passwd")
    path = scene_dir / "s.toml"
    path.write_text(SCENE.format(file=file))
    with pytest.raises(SceneError) as err:
        load_scene(path)
    msg = str(err.value)
    assert "outside the scene's folder" in msg or "no such file" in msg
    assert "root:" not in msg and "\n" not in msg
    line = _refused(["run", str(path), "--dry-run"], capsys)
    assert "root:" not in line


def test_a_spectrum_error_names_the_line_not_its_content(tmp_path):
    from femgran.study import SceneError, load_scene

    rows = [f"{100 + 10 * i},{1.0}" for i in range(30)]
    rows[7] = "secret-token-abc,1"
    (tmp_path / "m.csv").write_text("f_Hz,amplitude\n" + "\n".join(rows) + "\n")
    path = tmp_path / "s.toml"
    path.write_text(SCENE.format(file="m.csv"))
    with pytest.raises(SceneError, match=r"m.csv:9: needs two numbers") as err:
        load_scene(path)
    assert "secret" not in str(err.value)
    # --data-dir widens where data may come from; the same file then reads (and fails on its content)
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / "s.toml").write_text(SCENE.format(file=str(tmp_path / "m.csv")))
    with pytest.raises(SceneError, match="outside the scene's folder"):
        load_scene(other / "s.toml")
    with pytest.raises(SceneError, match=r"m.csv:9"):
        load_scene(other / "s.toml", data_dirs=[tmp_path])


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "dev-urandom"])
def test_a_scene_or_spectrum_that_is_not_a_regular_file_is_refused(kind, tmp_path, capsys):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    target = {"fifo": str(fifo), "dev-zero": "/dev/zero", "dev-urandom": "/dev/urandom"}[kind]
    line = _refused(["run", target, "--dry-run"], capsys)
    assert "regular file" in line
    spectrum_fifo = tmp_path / "spec.csv"
    os.mkfifo(spectrum_fifo)
    path = tmp_path / "s.toml"
    path.write_text(SCENE.format(file="spec.csv"))
    line = _refused(["run", str(path), "--dry-run"], capsys)
    assert "regular file" in line and "s.toml" in line


# ----------------------------------------------------------------------------- size guards, one home (femgran.limits)


def _box_mesh(path, n):
    """A structured tetrahedral mesh of a 10 mm cube, n cells a side (5 tetrahedra per cell)."""
    import meshio
    import numpy as np

    x = np.linspace(0, 0.01, n + 1)
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    idx = np.arange((n + 1) ** 3).reshape(n + 1, n + 1, n + 1)
    c = [a.ravel() for a in (idx[:-1, :-1, :-1], idx[1:, :-1, :-1], idx[1:, 1:, :-1], idx[:-1, 1:, :-1],
                             idx[:-1, :-1, 1:], idx[1:, :-1, 1:], idx[1:, 1:, 1:], idx[:-1, 1:, 1:])]
    tets = np.vstack([np.c_[c[a], c[b], c[d], c[e]] for a, b, d, e in
                      [(0, 1, 3, 4), (1, 2, 3, 6), (1, 4, 5, 6), (3, 4, 6, 7), (1, 3, 4, 6)]])
    meshio.write(path, meshio.Mesh(np.c_[X.ravel(), Y.ravel(), Z.ravel()], [("tetra", tets)]))


def test_count_dofs_is_exact_on_a_small_mesh(tmp_path):
    """P2 on tetra4: 3 (vertices + edges); the structured cube has (n+1)^3 vertices and a known edge count."""
    from femgran.fem import read_mesh
    from femgran.fem.elasticity import assemble_elasticity, count_dofs
    from femgran.materials import NDFEB

    _box_mesh(tmp_path / "box.vtu", 3)
    mesh = read_mesh(tmp_path / "box.vtu")
    for order in (1, 2):
        model = assemble_elasticity(mesh, NDFEB, element_order=order, clamp=(), fix={})
        assert count_dofs(mesh, order) == model.ndof


def test_a_mesh_beyond_the_machine_is_refused_before_assembly(tmp_path, monkeypatch, capsys):
    import femgran.limits as limits

    _box_mesh(tmp_path / "big.vtu", 12)  # 20k DOF at P2: the limit is lowered to it rather than the mesh raised
    monkeypatch.setattr(limits, "MAX_DOF", 1e4)
    line = _refused(["modes", "--mesh", str(tmp_path / "big.vtu")], capsys)
    assert "DOF" in line and "--force" in line


@pytest.mark.parametrize("name, text, words", [
    ("f-range", "[study]\ncompute = [\"dispersion\"]\nf_range_Hz = [100, 2e9]\n", ["f_range_Hz", "1e+09"]),
    ("magnets", "[study]\ncompute = [\"magnet-modes\"]\n" + "".join(
        f"[[magnets]]\nname = \"m{i}\"\ndiameter_mm = 10\nheight_mm = 4\n" for i in range(500)),
     ["at most 50", "500"]),
])
def test_scene_size_guards(name, text, words, tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(text + "[beads]\ndiameter_mm = 15.875\n[contacts]\nF0_N = 4\nF_N = 10\n")
    line = _refused(["run", str(path), "--dry-run"], capsys)
    assert all(w in line for w in words), line


def test_the_planner_refuses_a_study_beyond_the_time_budget_unless_forced(monkeypatch):
    import femgran.limits as limits
    import femgran.study.plan as plan_module
    from femgran._cache import ResultCache
    from femgran.study import default_scene_path, load_scene, plan_scene

    plan = plan_scene(load_scene(default_scene_path()), ResultCache(enabled=False))
    plan_module.check_plan_budget(plan, workers=2)  # the paper's study fits
    monkeypatch.setattr(plan_module, "SECONDS_PER_FEM_SOLVE", limits.TIME_BUDGET_S)
    with pytest.raises(ValueError, match="FEM solves.*--force"):
        plan_module.check_plan_budget(plan, workers=2)
    plan_module.check_plan_budget(plan, workers=2, force=True)


@pytest.mark.parametrize("argv, words", [
    (["table", "--out", "t", "--heights-mm"] + [f"{10 + 0.1 * i:.1f}" for i in range(300)], ["300 geometries", "--force"]),
    (["compliance", "--f-Hz"] + ["1000"] * 100_001, ["--f-Hz", "100000"]),
    (["calibrate", "--diameter-mm", "1e300"], ["--diameter-mm"]),
    (["calibrate", "--target-f-Hz", "1e-320"], ["--target-f-Hz"]),
    (["convergence", "--factors", "1e-300"], ["--factors"]),
    (["convergence", "--factors", "1e-300", "--force"], ["--factors"]),
    (["force-table", "--out", "t", "--diameters-mm", "10", "--heights-mm", "4", "--level", "1e-300"], ["--level"]),
    (["force", "--diameter-mm", "10", "--height-mm", "4", "--level", "1e-300"], ["--level"]),
])
def test_values_that_overflowed_are_refused_naming_the_option(argv, words, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    line = _refused(argv, capsys)
    assert all(w in line for w in words), line
    assert list(tmp_path.iterdir()) == []


def test_a_missing_backend_says_how_to_install_it(capsys):
    from femgran.fem.solvers import available_backends

    if "cholmod" in available_backends():
        pytest.skip("scikit-sparse is installed here")
    line = _refused(["modes", "--backend", "cholmod"], capsys)
    assert "femgran[cholmod]" in line and "libsuitesparse-dev" in line


def test_the_jacobi_solver_fails_as_a_computation():
    import numpy as np

    from femgran._eigen import jacobi_eigh
    from femgran.errors import ComputationError

    B = np.random.default_rng(0).normal(size=(2, 6, 6))
    with pytest.raises(ComputationError, match="did not converge"):
        jacobi_eigh(B + B.transpose(0, 2, 1), max_sweeps=0)


# ----------------------------------------------------------------------------- the cache trusts nothing it reads


def _stored(cache, kind="test-kind", key="k" * 32):
    import numpy as np

    cache.store(kind, key, {"f": np.array([1.0, 2.0, 3.0])}, {"F_N": 10.0})
    return kind, key


def test_an_edited_or_nonfinite_entry_is_rejected_and_said_once(tmp_path, capsys):
    import io
    import numpy as np

    from femgran._cache import ResultCache

    cache = ResultCache(tmp_path)
    kind, key = _stored(cache)
    assert cache.load(kind, key)[1] == {"F_N": 10.0}
    p = cache.path(kind, key)
    with np.load(p, allow_pickle=False) as z:
        parts = {k: z[k] for k in z.files}
    parts["f"] = np.array([1.0, np.nan, 3.0])  # valid npz, digest of the old content
    buf = io.BytesIO()
    np.savez(buf, **parts)
    p.write_bytes(buf.getvalue())
    assert cache.load(kind, key) is None
    del parts["__sha256__"]  # no digest at all
    buf = io.BytesIO()
    np.savez(buf, **parts)
    p.write_bytes(buf.getvalue())
    assert cache.load(kind, key) is None
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "failed its check" in err
    assert [r[2] for r in cache.rejected] == ["its content does not match its SHA-256", "it has no digest"]


def test_a_consistent_entry_with_a_nonphysical_value_is_rejected(tmp_path, capsys):
    """A forged entry with a correct digest still meets the kind's check (here: a -1e300 N pull)."""
    from femgran._cache import ResultCache
    from femgran.fem.magnetostatics import table

    cache = ResultCache(tmp_path)
    good = table.ForceResult(F_N=27.7, F_error_estimate_rel=1e-4, gap_um=0.0, B_face_center_T=0.5, method="fem",
                             ndof=1000, timings_s={}, gaps_solved_um=(20.0, 10.0, 5.0), F_at_gaps_N=(27.0, 27.3, 27.5))
    cache.store(table.CACHE_KIND, "a" * 32, *table._record(good, {}))
    assert table._load(cache, "a" * 32).F_N == pytest.approx(27.7)
    bad = table.ForceResult(**{**good.__dict__, "F_N": -1e300})
    cache.store(table.CACHE_KIND, "b" * 32, *table._record(bad, {}))
    assert table._load(cache, "b" * 32) is None
    assert "failed its check" in capsys.readouterr().err


def test_a_cached_magnet_solution_with_nan_or_wrong_shapes_is_solved_again(tmp_path):
    import numpy as np

    from femgran._cache import ResultCache
    from femgran.fem.magnet import MagnetSpec
    from femgran.fem.solution import solve_magnet
    from femgran.study.run import _load_solution

    sol = solve_magnet(MagnetSpec(diameter=0.01, height=0.004, mesh_size=0.004), 0.0, min_modes=4, reduce=False)
    cache = ResultCache(tmp_path)
    arrays, meta = sol.to_record()
    cache.store("magnet-solution", "g" * 32, arrays, meta)
    assert _load_solution(cache, "g" * 32).f_flex1_Hz == pytest.approx(sol.f_flex1_Hz)
    cache.store("magnet-solution", "n" * 32, {**arrays, "frequencies": arrays["frequencies"] * np.nan}, meta)
    cache.store("magnet-solution", "s" * 32, {**arrays, "gains": arrays["gains"][:, :3]}, meta)
    assert _load_solution(cache, "n" * 32) is None
    assert _load_solution(cache, "s" * 32) is None
    assert len(cache.rejected) == 2


def test_a_full_cache_disk_is_said_once(tmp_path, monkeypatch, capsys):
    import femgran._cache as cache_module

    cache = cache_module.ResultCache(tmp_path)

    def full(path, data):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cache_module, "atomic_write_bytes", full)
    for i in range(4):
        _stored(cache, key=f"{i}" * 32)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left" in err and "not cached" in err


# ----------------------------------------------------------------------------- mesh defects: one line, before assembly


def _tet_file(path, points, tets):
    import meshio
    import numpy as np

    meshio.write(path, meshio.Mesh(np.asarray(points, float), [("tetra", np.asarray(tets))]))


_P = [[0, 0, 0], [1e-2, 0, 0], [0, 1e-2, 0], [0, 0, 1e-2]]


@pytest.mark.parametrize("name, make, words", [
    ("truncated.vtu", lambda p: p.write_bytes(TALL_VTU.read_bytes()[:3000]), ["truncated.vtu", "cannot read"]),
    ("empty.vtu", lambda p: p.write_bytes(b""), ["empty.vtu", "cannot read"]),
    ("garbage.vtu", lambda p: p.write_bytes(os.urandom(4096)), ["garbage.vtu", "cannot read"]),
    ("misnamed.vtu", lambda p: p.write_text("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n"), ["misnamed.vtu"]),
    ("surface.stl", lambda p: p.write_text("solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                                          "vertex 0 1 0\nendloop\nendfacet\nendsolid s\n"), ["surface.stl"]),
    ("oor.vtu", lambda p: _tet_file(p, _P, [[0, 1, 2, 7]]), ["node index 7"]),
    ("neg.vtu", lambda p: _tet_file(p, _P, [[0, 1, 2, -1]]), ["node index -1"]),
    ("flat.vtu", lambda p: _tet_file(p, [[0, 0, 0], [1e-2, 0, 0], [0, 1e-2, 0], [1e-2, 1e-2, 0]], [[0, 1, 2, 3]]),
     ["zero volume"]),
    ("dup.vtu", lambda p: _tet_file(p, _P + [_P[3]], [[0, 1, 2, 3], [0, 1, 2, 4]]), ["one place"]),
    ("huge.vtu", lambda p: _tet_file(p, [[x * 1e32 for x in q] for q in _P], [[0, 1, 2, 3]]), ["spans", "--mesh-units"]),
    ("tiny.vtu", lambda p: _tet_file(p, [[x * 1e-28 for x in q] for q in _P], [[0, 1, 2, 3]]), ["spans"]),
])
def test_a_bad_mesh_is_one_line_naming_it(name, make, words, tmp_path, monkeypatch, capsys):
    import warnings

    monkeypatch.chdir(tmp_path)
    make(tmp_path / name)
    before = _snapshot(tmp_path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        line = _refused(["modes", "--mesh", name], capsys)
    assert not caught, [str(w.message) for w in caught]
    assert all(w in line for w in words), line
    assert _snapshot(tmp_path) == before


def test_more_modes_than_a_mesh_has_names_n(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _tet_file(tmp_path / "one_tet.vtu", _P, [[0, 1, 2, 3]])
    line = _refused(["modes", "--mesh", "one_tet.vtu", "--n", "40"], capsys)
    assert "--n 40" in line


def test_a_newline_in_a_scene_name_keeps_the_error_on_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    line = _refused(["run", "bad\nname.toml", "--dry-run"], capsys)
    assert "bad\\nname.toml" in line


_NO_MAIN_GUARD = """
from femgran._cache import ResultCache
from femgran.fem.magnetostatics.array_table import array_force_table

# no `if __name__ == "__main__":` - every spawned worker runs this again
array_force_table([0.004], [0.004, 0.008], polarities=("alternating",), beads=1, level=8.0, workers=2,
                  cache=ResultCache({folder!r}), progress=False)
print("finished")
"""


def test_a_script_without_a_main_guard_fails_instead_of_hanging(tmp_path):
    """A user's script that runs a cached table on workers without ``if __name__ == "__main__":``: each spawned
    worker re-runs it and would wait forever for the entries its parent has claimed. It must stop, saying why."""
    import subprocess
    import sys

    script = tmp_path / "no_guard.py"
    script.write_text(_NO_MAIN_GUARD.format(folder=str(tmp_path / "cache")))
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=180, cwd=tmp_path)
    assert out.returncode != 0 and "finished" not in out.stdout
    assert "if __name__ == '__main__':" in out.stderr, out.stderr[-2000:]
    # the parent's own error, the last line, names the guard beside the other causes of a dying worker
    assert "`if __name__ == '__main__':`" in out.stderr.strip().splitlines()[-1], out.stderr[-2000:]
