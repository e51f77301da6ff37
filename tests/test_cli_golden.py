"""Every command's ``--json`` output against a golden file recorded before the layers were moved.

The golden file (``tests/golden/cli_json.json``) was written by this test with
``FEMGRAN_REGEN_GOLDEN=1`` on the code before the restructuring. It pins the contract (keys,
lengths, strings) and the physics, not one BLAS build's round-off: a dropped key fails, and so
does a number that moves by more than what the number is allows -- lattice quantities by
``LATTICE_RTOL`` (1e-7 relative), finite-element quantities at the case's fixed coarse mesh by
``FEM_RTOL`` (1e-5 relative), each judged against the larger of itself and its list's largest
magnitude (an exact zero beside a large entry gets an absolute bound); members of a degenerate
set of modes (frequencies within the tolerance) are compared as a set. Keys may be added (the
JSON keys are a contract users' scripts rely on; additions are not breaking). Timings and
other run-dependent fields are left out of the comparison; round-off diagnostics are bounded.
FEM cases use a coarse mesh so the whole file runs in well under a minute.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from pathlib import Path

import pytest
from _support import FEM_RTOL, LATTICE_RTOL, RESIDUAL_MAX

from femgran.cli import main

GOLDEN = Path(__file__).parent / "golden" / "cli_json.json"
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


def _degenerate_groups(items, rtol):
    """Index runs of a list of modes (dicts with ``f_Hz``) whose frequencies agree to ``rtol``."""
    groups, run = [], [0]
    for i in range(1, len(items)):
        a, b = items[run[-1]]["f_Hz"], items[i]["f_Hz"]
        if math.isclose(a, b, rel_tol=rtol):
            run.append(i)
        else:
            groups.append(run)
            run = [i]
    return groups + [run] if items else []


def _compare(got, want, rtol, path="$", scale=0.0):
    """Differences between two JSON trees: keys, lengths, strings exactly; numbers to ``rtol``.

    A number is compared relative to itself or to the largest number of its list,
    whichever is larger (so [0.5, 1e-17] and [0.5, 3e-18] agree). A list of modes
    (dicts with ``f_Hz``) is compared per degenerate group, as a set: any order of a
    group's members that agrees passes.
    """
    if isinstance(want, dict):
        assert isinstance(got, dict), path
        # every recorded key stays (a contract); keys added later are allowed
        assert set(want) <= set(got), f"{path}: keys {sorted(set(want) - set(got))} are gone"
        for k in want:
            if k in ROUNDOFF:  # zero in exact arithmetic: its order of magnitude, under an absolute bound
                assert got[k] <= max(10 * want[k], RESIDUAL_MAX), f"{path}.{k}: {got[k]!r} >> {want[k]!r}"
            else:
                _compare(got[k], want[k], rtol, f"{path}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), f"{path}: length"
        if want and all(isinstance(w, dict) and "f_Hz" in w for w in want):
            for group in _degenerate_groups(want, rtol):
                errors = []
                for perm in itertools.permutations(group):
                    try:
                        for i, j in zip(group, perm):
                            _compare(got[j], want[i], rtol, f"{path}[{i}]")
                        break
                    except AssertionError as exc:
                        errors.append(exc)
                else:
                    raise errors[0]
            return
        s = _scale(want)
        for i, (g, w) in enumerate(zip(got, want)):
            _compare(g, w, rtol, f"{path}[{i}]", s)
    elif isinstance(want, bool) or want is None or isinstance(want, str):
        assert got == want, f"{path}: {got!r} != {want!r}"
    else:
        assert isinstance(got, (int, float)) and not isinstance(got, bool), path
        scale = max(abs(want), scale, 1e-300)
        assert math.isclose(got, want, rel_tol=rtol, abs_tol=rtol * scale), \
            f"{path}: {got!r} != {want!r} (rel {abs(got - want) / scale:.2e}, allowed {rtol:g})"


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
    got = _run(capsys, CASES[name])
    if golden is None:  # regenerate (only ever on purpose)
        data = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
        data[name] = {"argv": CASES[name], "json": got}
        GOLDEN.parent.mkdir(exist_ok=True)
        GOLDEN.write_text(json.dumps(data, indent=1, sort_keys=True))
        pytest.skip("golden file regenerated")
    assert golden[name]["argv"] == CASES[name], "the invocation changed: regenerate on purpose"
    _compare(got, golden[name]["json"], FEM_RTOL if name in FEM_CASES else LATTICE_RTOL)


def test_compare_detects_a_changed_number():
    rtol = LATTICE_RTOL
    with pytest.raises(AssertionError):
        _compare({"a": [1.0, 2.0 * (1 + 10 * rtol)]}, {"a": [1.0, 2.0]}, rtol)
    _compare({"a": [1.0, 2.0 * (1 + 0.1 * rtol)]}, {"a": [1.0, 2.0]}, rtol)  # round-off passes
    with pytest.raises(AssertionError):
        _compare({"a": 1.0}, {"a": 1.0, "b": 2}, rtol)  # a key gone
    _compare({"a": 1.0, "b": 2}, {"a": 1.0}, rtol)  # a key added
    _compare({"k": [0.5, 3e-18]}, {"k": [0.5, 5e-17]}, rtol)  # round-off beside 0.5
    with pytest.raises(AssertionError):
        _compare({"k": [0.5, 1e-6]}, {"k": [0.5, 5e-17]}, rtol)  # an exact zero that is not
    with pytest.raises(AssertionError):
        _compare({"residual": 1e-6}, {"residual": 1e-12}, rtol)  # a round-off diagnostic grown


def test_compare_takes_a_degenerate_pair_as_a_set():
    pair = [{"f_Hz": 100.0, "polarisation": "x"}, {"f_Hz": 100.0 * (1 + 1e-9), "polarisation": "z"}]
    _compare(pair[::-1], pair, FEM_RTOL)  # the pair's two members in the other order
    split = [{"f_Hz": 100.0, "polarisation": "x"}, {"f_Hz": 101.0, "polarisation": "z"}]
    with pytest.raises(AssertionError):
        _compare(split[::-1], split, FEM_RTOL)  # not degenerate: the order is part of the contract
    with pytest.raises(AssertionError):
        _compare([{"f_Hz": 100.0, "polarisation": "x"}, {"f_Hz": 100.0, "polarisation": "x"}], pair, FEM_RTOL)
