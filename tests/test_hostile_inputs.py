"""The fast subset of benchmarks/hostile_inputs.py, in-process through ``femgran.cli.main``.

The case list and the classifier come from the benchmark script (``benchmarks/`` is
not a package: it is loaded by path). Only the cases of its ``QUICK`` list run here:
no finite elements, no large output. The contract (DESIGN §8-9): bad input -> exit 2
and one stderr line before any work, no output folder; a failed computation -> exit 1,
one line; valid input -> exit 0, a JSON object without NaN or inf; never a traceback.
"""

import importlib.util
import sys
import time
import warnings
from pathlib import Path

import pytest

from femgran.cli import main

_SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "hostile_inputs.py"


def _load_script():
    name = "femgran_bench_hostile_inputs"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, _SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while the file runs
    spec.loader.exec_module(module)
    return module


hostile = _load_script()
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
