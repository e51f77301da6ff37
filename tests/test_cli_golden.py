"""Every command's ``--json`` output against a golden file, and against its schema (``femgran.cli.json_output``).

The golden file (``tests/golden/cli_json.json``) was written by this test with
``FEMGRAN_REGEN_GOLDEN=1``: the first 15 cases on the code before the layers were moved, the
cases of the other commands (run, calibrate, convergence, table, force, force-table,
array-force, array-force-table, the --mesh and --top variants) when they were added; keys the
commands gained since (``rotation_residual``, the run-dependent keys below, calibrate's ``method``) were
merged into the recorded cases without touching their numbers; ``array-force`` was regenerated when the array mesh's
optimiser threshold changed: its level-8 mesh (about 600 unknowns, chosen for speed, far from
converged: F0's own error estimate was 61 %) moved F from 13.2 to 10.3 N and F0 from 1.37 to 5.89 N, and again when the Hertz flats were rounded to
3 digits (unrounded, the first solve's last bit reshaped that mesh): F 10.3 -> 11.5 N, F0 5.89 -> 2.70 N,
beyond both its old and new error estimates (32 % and 13 %): on so coarse a mesh the two-level estimate does
not bound the sensitivity to the mesh's shape, and the case is there for the contract, not the value. It pins the contract and the physics, not one
BLAS build's round-off: the KEY SETS are compared exactly at every depth (a renamed, dropped or
added key fails: change the schema and regenerate on purpose), lengths and strings exactly, and
a number may move by no more than what the number is allows -- lattice quantities by
``LATTICE_RTOL`` (1e-7 relative), finite-element quantities at the case's fixed coarse mesh by
``FEM_RTOL`` (1e-5 relative), magnetostatic forces on their fixed (deterministic) mesh by
``FORCE_RTOL`` (1e-6: Newton stops at a 1e-5 step and converges quadratically, so the result is
reproducible far below that), a calibrated height by ``CALIBRATE_RTOL`` (twice the calibration's
own 1e-5 stopping rule), each judged against the larger of itself and its list's largest
magnitude (an exact zero beside a large entry gets an absolute bound); members of a degenerate
set of modes (frequencies within the tolerance) are compared as a set. Timings, cache keys and
other run-dependent values are recorded as null and only their keys compared; round-off
diagnostics are bounded. Every output is also checked against its command's schema (keys and
JSON types), and the schema must list exactly the keys the recorded outputs hold.
FEM cases use a coarse mesh and the forces a coarse level so that each case takes seconds.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from pathlib import Path

import pytest
from _support import FEM_RTOL, LATTICE_RTOL, RESIDUAL_MAX, public_meshes

from femgran.cli import COMMAND_GROUPS, json_output, main
from femgran.study.scene import scenes_dir

GOLDEN = Path(__file__).parent / "golden" / "cli_json.json"
# keys whose values depend on the run (wall time, the cache key's hash) or on the machine, not on the
# physics: recorded as null, only their presence compared
VOLATILE = {"timings_s", "wall_s", "timings", "backend", "key"}
# round-off diagnostics: only their order of magnitude is a property of the code
ROUNDOFF = {"residual", "orthogonality_error", "rotation_residual"}
#: magnetostatic forces on a fixed mesh: Newton's 1e-5 stopping step, quadratic convergence
FORCE_RTOL = 1e-6
#: a calibrated height: calibrate_height stops at |f / target - 1| <= 1e-5, two runs within twice that
CALIBRATE_RTOL = 2e-5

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
    # the commands the first 15 cases did not cover, and the --mesh / --top variants of modes and compliance
    "modes-top": ["modes", "--n", "6", "--top", "bead-bonded", *COARSE],
    "modes-axisymmetric": ["modes", "--method", "axisymmetric", "--n", "6", "--height-mm", "4"],
    "modes-mesh": ["modes", "--mesh", "{rod}", "--material", "NdFeB", "--fix", "base:xyz", "--n", "4"],
    "compliance-mesh": ["compliance", "--mesh", "{rod}", "--material", "NdFeB", "--fix", "base:xyz",
                        "--interface", "top", "--f-Hz", "0", "1000"],
    "calibrate": ["calibrate", "--mesh-size-mm", "4"],
    "convergence": ["convergence", "--orders", "1", "--factors", "3", "2.5", "2"],
    "table": ["table", "--diameters-mm", "10", "--heights-mm", "10", "--forces-N", "10", "--shear-models", "hertz",
              "rough", "--f-Hz", "0", "1000", *COARSE, "--workers", "1", "--out", "{out}"],
    "force": ["force", "--diameter-mm", "10", "--height-mm", "4"],
    "force-table": ["force-table", "--diameters-mm", "10", "--heights-mm", "4", "--level", "8", "--workers", "1",
                    "--no-cache", "--out", "{out}"],
    "array-force": ["array-force", "--diameter-mm", "10", "--height-mm", "4", "--beads", "2", "--level", "8"],
    "array-force-table": ["array-force-table", "--diameters-mm", "10", "--heights-mm", "4", "--beads", "1",
                          "--level", "8", "--polarities", "equal", "--workers", "1", "--no-cache", "--out", "{out}"],
    "run-rigid": ["run", "{scenes}/rigid.toml", "--out", "{out}"],
    "run-dry-run": ["run", "{scenes}/magnet-modes.toml", "--dry-run", "--no-cache"],
}
#: cases above ~20 s: the patch definition refines its mesh to a_p / 8 about the patch (91k DOF, 30 s)
SLOW_CASES = {
    "compliance-patch": ["compliance", "--definition", "patch", "--patch-radius-mm", "1", *COARSE],
}
FEM_CASES = {"modes", "modes-axisymmetric", "compliance", "substrate", "substrate-rough", "coupled", "complex-bands-fem", "chain-fem",
             "modes-top", "modes-mesh", "compliance-mesh", "convergence", "table", "compliance-patch"}
RTOL = {"force": FORCE_RTOL, "array-force": FORCE_RTOL, "calibrate": CALIBRATE_RTOL}
#: run's keys that only a scene with the hypothesis item (or a joint test) emits: no fast case has one. The
#: slow test_paper_study runs the paper's study, whose ``femgran run --json`` checks them (json_output.check_keys).
RUN_HYPOTHESIS_ONLY = ("$.magnets[].", "$.hypotheses", "$.observed", "$.sweep", "$.finite_chain_bias",
                       "$.magnet_loss_factor", "$.paper_magnet", "$.joint")


def _command(argv) -> str:
    """The schema a command line's output follows."""
    return "run --dry-run" if argv[0] == "run" and "--dry-run" in argv else argv[0]


def _strip(obj):
    if isinstance(obj, dict):
        return {k: None if k in VOLATILE else _strip(v) for k, v in obj.items()}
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
        # the key set exactly: a renamed or dropped key breaks the contract; an added one changes the
        # schema (femgran.cli.json_output) and the golden file, both on purpose
        assert set(want) <= set(got), f"{path}: keys {sorted(set(want) - set(got))} are gone"
        assert set(got) <= set(want), (f"{path}: keys {sorted(set(got) - set(want))} are new: add them to "
                                       "femgran/cli/json_output.py and regenerate the golden file")
        for k in want:
            if k in ROUNDOFF and want[k] is not None and got[k] is not None:
                # zero in exact arithmetic: its order of magnitude, under an absolute bound
                assert got[k] <= max(10 * want[k], RESIDUAL_MAX), f"{path}.{k}: {got[k]!r} >> {want[k]!r}"
            else:
                _compare(got[k], want[k], rtol, f"{path}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), f"{path}: length"
        if want and all(isinstance(w, dict) and isinstance(w.get("f_Hz"), (int, float)) for w in want):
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


def _placeholders(obj, places):
    """``obj`` with the run's paths (a temporary --out, the rod mesh) written as their placeholders."""
    if isinstance(obj, dict):
        return {k: _placeholders(v, places) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_placeholders(v, places) for v in obj]
    if isinstance(obj, str):
        for name, value in places.items():
            obj = obj.replace(value, "{" + name + "}")
    return obj


def _run(capsys, argv, places):
    """The command's --json output as printed, checked against its schema, and as compared (paths, volatile)."""
    code = main([a.format(**places) for a in argv] + ["--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    raw = json.loads(out)
    json_output.check(_command(argv), raw)  # keys and JSON types
    return _strip(_placeholders(raw, places))


@pytest.fixture(scope="module")
def golden():
    if os.environ.get("FEMGRAN_REGEN_GOLDEN"):
        return None
    return json.loads(GOLDEN.read_text())


@pytest.fixture(scope="module")
def rod(tmp_path_factory):
    """A user's mesh for the --mesh cases: a P1 rod D = 10 mm, H = 40 mm at h = 4 mm (base, top, side)."""
    return str(public_meshes.cylinder(tmp_path_factory.mktemp("rod") / "rod.msh", 0.01, 0.04, 0.004, order=1))


@pytest.mark.parametrize("name", sorted(CASES) + [pytest.param(n, marks=pytest.mark.slow) for n in SLOW_CASES])
def test_cli_json_matches_golden(name, golden, capsys, tmp_path, request):
    argv = {**CASES, **SLOW_CASES}[name]
    places = {"out": str(tmp_path / "out"), "scenes": str(scenes_dir())}
    if "{rod}" in argv:
        places["rod"] = request.getfixturevalue("rod")
    got = _run(capsys, argv, places)
    if golden is None:  # regenerate (only ever on purpose)
        data = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
        data[name] = {"argv": argv, "json": got}
        GOLDEN.parent.mkdir(exist_ok=True)
        GOLDEN.write_text(json.dumps(data, indent=1, sort_keys=True))
        pytest.skip("golden file regenerated")
    assert golden[name]["argv"] == argv, "the invocation changed: regenerate on purpose"
    _compare(got, golden[name]["json"], RTOL.get(argv[0], FEM_RTOL if name in FEM_CASES else LATTICE_RTOL))


def test_every_command_has_a_schema_and_a_golden_case():
    commands = {c for cs in COMMAND_GROUPS.values() for c in cs} | {"run --dry-run"}
    assert set(json_output.SCHEMAS) == commands
    assert {_command(a) for a in {**CASES, **SLOW_CASES}.values()} == commands


def test_the_schemas_list_exactly_the_keys_the_commands_emit():
    """Every key of every recorded output is in its command's schema, and every key of a schema is in some
    recorded output (the golden comparison above holds each live output to its record's keys exactly)."""
    golden = json.loads(GOLDEN.read_text())
    seen: dict = {}
    for name, case in golden.items():
        command = _command(case["argv"])
        seen.setdefault(command, set()).update(json_output.emitted_paths(command, case["json"]))
    assert set(golden) == set(CASES) | set(SLOW_CASES)
    for command in json_output.SCHEMAS:
        listed = json_output.schema_paths(command)
        if command == "run":
            listed = {p for p in listed if not p.startswith(RUN_HYPOTHESIS_ONLY)}
        assert listed == seen[command], (command, sorted(listed - seen[command]))


def test_check_keys_detects_a_renamed_dropped_or_unlisted_key():
    golden = json.loads(GOLDEN.read_text())
    force = dict(golden["force"]["json"])
    json_output.check_keys("force", force)
    force["F_newton"] = force.pop("F_N")  # renamed: one key gone, one unlisted
    with pytest.raises(json_output.ContractError, match=r"\$\.F_N: missing.*\$\.F_newton: not in the schema|"
                                                          r"\$\.F_newton: not in the schema.*\$\.F_N: missing"):
        json_output.check_keys("force", force)
    coupled = json.loads(json.dumps(golden["coupled"]["json"]))
    del coupled["planes"]["sagittal"]["zgv"][0]["band"]  # deep inside: a map of objects, a list of objects
    with pytest.raises(json_output.ContractError, match=r"planes\.\*\.zgv\[\]\.band: missing"):
        json_output.check_keys("coupled", coupled)
    with pytest.raises(json_output.ContractError, match="is not number"):
        json_output.check("fit-shear", {"Kt_S": "2e6", "eta2": 0.27, "gap_edge_Hz": 1870.0})
    json_output.check_keys("calibrate", {"height_mm": 42.9, "f_Hz": 3400.0, "method": "3d"})  # "note" is conditional
    assert "F_N: number [N]" in json_output.describe("force")


def test_compare_detects_a_changed_number():
    rtol = LATTICE_RTOL
    with pytest.raises(AssertionError):
        _compare({"a": [1.0, 2.0 * (1 + 10 * rtol)]}, {"a": [1.0, 2.0]}, rtol)
    _compare({"a": [1.0, 2.0 * (1 + 0.1 * rtol)]}, {"a": [1.0, 2.0]}, rtol)  # round-off passes
    with pytest.raises(AssertionError):
        _compare({"a": 1.0}, {"a": 1.0, "b": 2}, rtol)  # a key gone
    with pytest.raises(AssertionError):
        _compare({"a": 1.0, "b": 2}, {"a": 1.0}, rtol)  # a key added: the schema and the golden change on purpose
    with pytest.raises(AssertionError):
        _compare({"b": 1.0}, {"a": 1.0}, rtol)  # a key renamed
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


def test_run_checks_what_it_prints_against_its_schema(monkeypatch, tmp_path, capsys):
    """``femgran run --json`` checks the object its builder made before printing it: a key no schema lists fails."""
    from femgran.cli import json_output

    built = json_output.run
    monkeypatch.setattr(json_output, "run", lambda result: {**built(result), "unlisted": 1})
    assert main(["run", str(scenes_dir() / "rigid.toml"), "--out", str(tmp_path / "out"), "--json"]) == 1
    out, err = capsys.readouterr()
    assert out == "" and "$.unlisted: not in the schema" in err and "json_output.py" in err
