"""Every command's ``--json`` output against a golden file recorded before the layers were moved.

The golden file (``tests/golden/cli_json.json``) was written by this test with
``FEMGRAN_REGEN_GOLDEN=1`` on the code before the restructuring; a change that
drops a key or moves a number by more than 1e-10 (relative) fails here (keys may
be added: the JSON keys are a contract users' scripts rely on, additions are not
breaking). Timings and
other run-dependent fields are left out of the comparison. FEM cases use a coarse
mesh so the whole file runs in well under a minute.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest

from femgran.cli import main

GOLDEN = Path(__file__).parent / "golden" / "cli_json.json"
RTOL = 1e-10
# keys whose values depend on the run (wall time) or on the machine, not on the physics
VOLATILE = {"timings_s", "wall_s", "timings", "backend"}
# round-off diagnostics: only their order of magnitude is a property of the code
ROUNDOFF = {"residual", "orthogonality_error"}

COARSE = ["--mesh-size-mm", "3"]
CASES = {
    "stiffness": ["stiffness"],
    "stiffness-rough": ["stiffness", "--shear-model", "rough", "--lambda-um", "3"],
    "dispersion": ["dispersion", "--nk", "41"],
    "dispersion-fitted": ["dispersion", "--Kt-S-N-per-m", "2.36e6", "--nk", "41", "--plane", "sagittal"],
    "fit-shear": ["fit-shear", "--gap-edge-Hz", "1870"],
    "complex-bands-rigid": ["complex-bands", "--f-range-Hz", "500", "6000", "12"],
    "chain-rigid": ["chain", "--beads", "5", "--f-range-Hz", "200", "8000", "40"],
    "chain-rigid-displacement": ["chain", "--beads", "15", "--drive", "z", "--drive-kind", "displacement",
                                 "--f-range-Hz", "200", "8000", "30"],
    "modes": ["modes", "--n", "6", "--no-error-estimate", *COARSE],
    "compliance": ["compliance", "--f-Hz", "0", "1000", "2000", *COARSE],
    "substrate": ["substrate", *COARSE],
    "substrate-rough": ["substrate", "--shear-model", "rough", *COARSE],
    "coupled": ["coupled", "--nk", "21", "--plane", "sagittal", *COARSE],
    "complex-bands-fem": ["complex-bands", "--substrate", "fem", "--f-range-Hz", "500", "3000", "6", *COARSE],
    "chain-fem": ["chain", "--substrate", "fem", "--beads", "5", "--f-range-Hz", "300", "3000", "12", *COARSE],
}
FEM_CASES = {"modes", "compliance", "substrate", "substrate-rough", "coupled", "complex-bands-fem", "chain-fem"}


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in VOLATILE}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _scale(values):
    """Largest magnitude among a list's numbers (a round-off imaginary part is judged against it)."""
    nums = [abs(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)]
    return max(nums, default=0.0)


def _compare(got, want, path="$", scale=0.0):
    """Differences between two JSON trees: keys, lengths, strings exactly; numbers to RTOL.

    A number is compared relative to itself or to the largest number of its list,
    whichever is larger (so [0.5, 1e-17] and [0.5, 3e-18] agree).
    """
    if isinstance(want, dict):
        assert isinstance(got, dict), path
        # every recorded key stays (a contract); keys added later are allowed
        assert set(want) <= set(got), f"{path}: keys {sorted(set(want) - set(got))} are gone"
        for k in want:
            if k in ROUNDOFF:
                assert got[k] <= 10 * want[k] + 1e-13, f"{path}.{k}: {got[k]!r} >> {want[k]!r}"
            else:
                _compare(got[k], want[k], f"{path}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), f"{path}: length"
        s = _scale(want)
        for i, (g, w) in enumerate(zip(got, want)):
            _compare(g, w, f"{path}[{i}]", s)
    elif isinstance(want, bool) or want is None or isinstance(want, str):
        assert got == want, f"{path}: {got!r} != {want!r}"
    else:
        assert isinstance(got, (int, float)) and not isinstance(got, bool), path
        scale = max(abs(want), scale, 1e-300)
        assert math.isclose(got, want, rel_tol=RTOL, abs_tol=RTOL * scale), \
            f"{path}: {got!r} != {want!r} (rel {abs(got - want) / scale:.2e})"


def _run(capsys, argv):
    code = main(argv + ["--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return _strip(json.loads(out))


@pytest.fixture(scope="module")
def golden():
    if os.environ.get("FEMGRAN_REGEN_GOLDEN"):
        return None
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("name", sorted(CASES))
def test_cli_json_matches_golden(name, golden, capsys):
    if name in FEM_CASES:
        pytest.importorskip("gmsh")
    got = _run(capsys, CASES[name])
    if golden is None:  # regenerate (only ever on purpose)
        data = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
        data[name] = {"argv": CASES[name], "json": got}
        GOLDEN.parent.mkdir(exist_ok=True)
        GOLDEN.write_text(json.dumps(data, indent=1, sort_keys=True))
        pytest.skip("golden file regenerated")
    assert golden[name]["argv"] == CASES[name], "the invocation changed: regenerate on purpose"
    _compare(got, golden[name]["json"])


def test_compare_detects_a_changed_number():
    with pytest.raises(AssertionError):
        _compare({"a": [1.0, 2.0 * (1 + 1e-8)]}, {"a": [1.0, 2.0]})
    with pytest.raises(AssertionError):
        _compare({"a": 1.0}, {"a": 1.0, "b": 2})  # a key gone
    _compare({"a": 1.0, "b": 2}, {"a": 1.0})  # a key added
    _compare({"k": [0.5, 3e-18]}, {"k": [0.5, 5e-17]})  # round-off beside 0.5
