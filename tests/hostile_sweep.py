"""Hostile inputs against the ``femgran`` command line (DESIGN §8-9).

A sweep of bad, absurd and borderline invocations of every subcommand, plus a set
of malformed scene files for ``femgran run``. Each case runs in its own
subprocess (``python -m femgran ...``) in a fresh temporary folder, with its own
``FEMGRAN_CACHE_DIR`` and a timeout, and is classified against the contract:

* bad input      -> exit 2, exactly one line on stderr, before any work, no output folder;
* failed compute -> exit 1, one line naming what failed;
* valid input    -> exit 0, a JSON object (``--json``) without NaN or inf, a whole output folder;
* never a traceback, a partial output folder, a NaN/inf in JSON, or a hang.

Classes: ``OK-refused``, ``OK-ran``, ``OK-failed`` or ``VIOLATION``. Usage::

    python tests/hostile_sweep.py [--jobs 2] [--timeout 60] [-k SUBSTRING] [--list]

The last line printed is ``N passed, M failed`` (failed = violations); the exit code
is 1 when there is any violation. The case list (:data:`CASES`) and the classifier
(:func:`classify`) are importable (``tests/test_hostile_inputs.py`` imports this module
and runs the cases marked ``inproc`` through ``femgran.cli.main``).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import hashlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

__all__ = ["Case", "CASES", "QUICK", "Outcome", "classify", "prepare", "snapshot", "run_case", "main"]

#: Expected outcomes.
REFUSE, RUN, FAIL, ANY, NOT_RUN = "refuse", "run", "fail", "any", "not-run"

#: Per-case wall-time limit [s]; a case needing longer is a finding by itself.
TIMEOUT_S = 60.0
#: After the timeout, SIGTERM; SIGKILL if the case has not stopped this much later [s].
TERM_GRACE_S = 10.0
#: A refusal (exit 2) slower than this started work before refusing.
SLOW_REFUSAL_S = 10.0
#: Coarse mesh for FEM cases that are not about the mesh.
MS = ["--mesh-size-mm", "3"]

#: Messages that betray an internal error reported as bad input or as a "failure".
INTERNAL_MARKERS = (
    "not JSON compliant", "cannot convert float", "math domain error", "division by zero",
    "invalid literal", "object has no attribute", "unsupported operand", "list index out of range",
    "index out of range", "out of bounds", "referenced before assignment", "is not subscriptable",
    "takes no arguments", "positional argument", "array must not contain infs or NaNs",
    "must not contain infs", "Singular matrix", "setting an array element", "could not broadcast",
)
#: Exception names that the catch-all of ``main`` reports as "failed: <Name>: ..." but that are
#: crashes, not failed computations naming what failed.
INTERNAL_EXCEPTIONS = (
    "ZeroDivisionError", "IndexError", "KeyError", "TypeError", "AttributeError", "OverflowError",
    "MemoryError", "RecursionError", "UnboundLocalError", "NameError", "AssertionError",
    "FloatingPointError", "LinAlgError", "ArpackNoConvergence", "ArpackError", "NotImplementedError",
    "FileNotFoundError", "IsADirectoryError", "PermissionError", "OSError", "UnicodeDecodeError",
    "BrokenPipeError", "StopIteration", "RuntimeError", "Exception",
)


@dataclass(frozen=True)
class Case:
    """One hostile invocation.

    ``argv`` follows ``femgran``; ``{scene}`` is replaced by the path of the case's scene
    file (``scene``, written into the case folder) and ``{scenes}`` by the folder of
    femgran's shipped scenes. ``prep`` lists things made in the case folder first:
    ``file:NAME`` (a regular file), ``foreign:NAME`` (a folder with someone's file),
    ``empty:NAME`` (an empty folder), ``prev:NAME`` (an earlier femgran output).
    ``fem``: the case may reach finite elements; ``inproc``: cheap enough to run
    in-process in the unit tests (no finite elements, no large output).
    """

    name: str
    argv: tuple
    expect: str = ANY
    prep: tuple = ()
    scene: str | bytes | None = None
    fem: bool = False
    inproc: bool = False
    note: str = ""


@dataclass
class Outcome:
    """What one case did and how it was classified."""

    case: Case
    code: int | None
    elapsed_s: float
    stdout: str
    stderr: str
    cls: str = ""
    problems: list = field(default_factory=list)
    notes: list = field(default_factory=list)  # remarks that do not break the contract

    @property
    def first_err(self) -> str:
        lines = [ln for ln in self.stderr.splitlines() if ln.strip()]
        return lines[0] if lines else ""

    @property
    def violation(self) -> bool:
        return self.cls == "VIOLATION"


# ============================================================================= the cases

CASES: list[Case] = []
_NAMES: set = set()


def case(name, argv, expect=ANY, **kw) -> None:
    if name in _NAMES:
        raise RuntimeError(f"duplicate case name {name}")
    _NAMES.add(name)
    CASES.append(Case(name=name, argv=tuple(str(a) for a in argv), expect=expect, **kw))


#: Hostile values for a numeric option: (label, text, what a positive-only option must do).
BAD_NUMBERS = (("neg", "-1"), ("zero", "0"), ("nan", "nan"), ("inf", "inf"), ("ninf", "-inf"),
               ("huge", "1e300"), ("word", "ten"))


def _numeric_sweep(cmd, base, options, *, fem=False, positive=True, extra_expect=None):
    """neg/zero/nan/inf/-inf/huge/word for each option; nan/inf/word are always refused."""
    for opt in options:
        for label, text in BAD_NUMBERS:
            if label in ("nan", "inf", "ninf", "word"):
                expect = REFUSE
            elif label in ("neg", "zero"):
                expect = REFUSE if positive else ANY
            else:
                expect = ANY
            if extra_expect and (opt, label) in extra_expect:
                expect = extra_expect[(opt, label)]
            case(f"{cmd}{opt}={label}", [cmd, *base, opt, text, "--json"], expect, fem=fem)


# ----------------------------------------------------------------------------- stiffness (no FEM)

_POSITIVE_CHAIN = ("--F0-N", "--F-N", "--bead-diameter-mm", "--bead-E-GPa", "--bead-rho-kg-m3",
                   "--magnet-E-GPa", "--magnet-rho-kg-m3", "--p")
_numeric_sweep("stiffness", [], _POSITIVE_CHAIN)
_numeric_sweep("stiffness", ["--shear-model", "rough"], ("--lambda-um",))
_numeric_sweep("stiffness", [], ("--Kt-S-N-per-m", "--eta2"), positive=False,
               extra_expect={("--Kt-S-N-per-m", "neg"): REFUSE, ("--eta2", "neg"): REFUSE})
for opt in ("--bead-nu", "--magnet-nu"):
    for label, text, exp in (("minus1", "-1", REFUSE), ("half", "0.5", REFUSE), ("big", "0.7", REFUSE),
                             ("nan", "nan", REFUSE), ("zero", "0", ANY), ("auxetic", "-0.5", ANY),
                             ("word", "ten", REFUSE)):
        case(f"stiffness{opt}={label}", ["stiffness", opt, text, "--json"], exp)
case("stiffness-control", ["stiffness", "--json"], RUN)
case("stiffness-rough-control", ["stiffness", "--shear-model", "rough", "--json"], RUN)
case("stiffness-missing-value", ["stiffness", "--F0-N"], REFUSE)
case("stiffness-unknown-option", ["stiffness", "--frobnicate", "3"], REFUSE)
case("stiffness-shear-model-banana", ["stiffness", "--shear-model", "banana"], REFUSE)
case("stiffness-shear-model-value", ["stiffness", "--shear-model", "value"], REFUSE,
     note="'value' is not offered by stiffness")
case("stiffness-KtS-and-eta2", ["stiffness", "--Kt-S-N-per-m", "1e6", "--eta2", "0.3", "--json"], REFUSE)
case("stiffness-tiny-force", ["stiffness", "--F0-N", "1e-300", "--F-N", "1e-300", "--json"])
case("stiffness-tiny-bead", ["stiffness", "--bead-diameter-mm", "1e-300", "--json"])
case("stiffness-huge-bead", ["stiffness", "--bead-diameter-mm", "1e200", "--json"])
case("stiffness-hex-float", ["stiffness", "--F0-N", "0x10", "--json"], REFUSE)
case("stiffness-comma-decimal", ["stiffness", "--F0-N", "4,5", "--json"], REFUSE)
case("stiffness-empty-number", ["stiffness", "--F0-N", "", "--json"], REFUSE)
case("stiffness-no-command", [], REFUSE)
case("stiffness-unknown-command", ["stifness"], REFUSE)
# --out
case("stiffness-out-file", ["stiffness", "--out", "afile"], REFUSE, prep=("file:afile",))
case("stiffness-out-under-file", ["stiffness", "--out", "afile/sub"], REFUSE, prep=("file:afile",))
case("stiffness-out-empty", ["stiffness", "--out", ""], REFUSE)
case("stiffness-out-blank", ["stiffness", "--out", "   "], REFUSE)
case("stiffness-out-dot", ["stiffness", "--out", "."], REFUSE)
case("stiffness-out-foreign", ["stiffness", "--out", "foreign"], REFUSE, prep=("foreign:foreign",))
case("stiffness-out-missing-value", ["stiffness", "--out"], REFUSE)
case("stiffness-out-empty-dir", ["stiffness", "--out", "empty", "--json"], RUN, prep=("empty:empty",))
case("stiffness-out-prev", ["stiffness", "--out", "prev", "--json"], RUN, prep=("prev:prev",))
case("stiffness-out-new-nested", ["stiffness", "--out", "a/b/c", "--json"], RUN)
case("stiffness-out-bad-value", ["stiffness", "--out", "o", "--F0-N", "-1"], REFUSE)
case("stiffness-out-prev-bad-value", ["stiffness", "--out", "prev", "--F0-N", "nan"], REFUSE, prep=("prev:prev",))
case("stiffness-out-dev-null", ["stiffness", "--out", "/dev/null"], REFUSE)
case("stiffness-out-proc", ["stiffness", "--out", "/proc/femgran-out"], REFUSE)

# ----------------------------------------------------------------------------- dispersion (no FEM)

for label, nk, exp in (("0", "0", REFUSE), ("neg", "-5", REFUSE), ("2", "2", REFUSE), ("3", "3", RUN),
                       ("1e7", "1e7", REFUSE), ("float", "2.5", REFUSE), ("word", "ten", REFUSE),
                       ("10M", "10000000", REFUSE), ("huge-int", "99999999999999999999", REFUSE),
                       ("1M", "1000000", ANY)):
    case(f"dispersion--nk={label}", ["dispersion", "--nk", nk, "--json"], exp)
case("dispersion-plane-diagonal", ["dispersion", "--plane", "diagonal"], REFUSE)
case("dispersion-eta2-nan", ["dispersion", "--eta2", "nan", "--nk", "5", "--json"], REFUSE)
case("dispersion-KtS-inf", ["dispersion", "--Kt-S-N-per-m", "inf", "--nk", "5", "--json"], REFUSE)
case("dispersion-KtS-zero", ["dispersion", "--Kt-S-N-per-m", "0", "--nk", "5", "--json"])
case("dispersion-KtS-tiny", ["dispersion", "--Kt-S-N-per-m", "1e-300", "--nk", "5", "--json"])
case("dispersion-KtS-huge", ["dispersion", "--Kt-S-N-per-m", "1e300", "--nk", "5", "--json"])
case("dispersion-eta2-huge", ["dispersion", "--eta2", "1e300", "--nk", "5", "--json"])
case("dispersion-eta2-zero", ["dispersion", "--eta2", "0", "--nk", "5", "--json"])
case("dispersion-F0-tiny", ["dispersion", "--F0-N", "1e-300", "--nk", "5", "--json"])
case("dispersion-p-huge", ["dispersion", "--p", "1e300", "--nk", "5", "--json"])
case("dispersion-p-tiny", ["dispersion", "--p", "1e-300", "--nk", "5", "--json"])
case("dispersion-out-file", ["dispersion", "--nk", "5", "--out", "afile"], REFUSE, prep=("file:afile",))
case("dispersion-out-control", ["dispersion", "--nk", "5", "--out", "d", "--json"], RUN)
case("dispersion-out-nk-bad", ["dispersion", "--nk", "1", "--out", "d"], REFUSE)
case("dispersion-KtS-and-eta2", ["dispersion", "--Kt-S-N-per-m", "1e6", "--eta2", "0.3"], REFUSE)

# ----------------------------------------------------------------------------- fit-shear (no FEM)

for label, v, exp in (("zero", "0", REFUSE), ("neg", "-1", REFUSE), ("nan", "nan", REFUSE), ("inf", "inf", REFUSE),
                      ("unreachable", "1e12", NOT_RUN), ("tiny", "1e-300", NOT_RUN), ("one", "1", ANY),
                      ("word", "ten", REFUSE), ("high", "5000", ANY)):
    case(f"fit-shear--gap-edge-Hz={label}", ["fit-shear", "--gap-edge-Hz", v, "--json"], exp)
case("fit-shear-control", ["fit-shear", "--json"], RUN)
case("fit-shear-KtS-given", ["fit-shear", "--Kt-S-N-per-m", "1e6"], REFUSE)
case("fit-shear-eta2-given", ["fit-shear", "--eta2", "0.3"], REFUSE)
case("fit-shear-F-neg", ["fit-shear", "--F-N", "-10"], REFUSE)
case("fit-shear-out-under-file", ["fit-shear", "--out", "afile/x"], REFUSE, prep=("file:afile",))

# ----------------------------------------------------------------------------- modes (FEM)

_numeric_sweep("modes", MS + ["--n", "4"], ("--height-mm", "--diameter-mm"), fem=True,
               extra_expect={("--height-mm", "huge"): REFUSE, ("--diameter-mm", "huge"): REFUSE})
for label, v, exp in (("0", "0", REFUSE), ("neg", "-3", REFUSE), ("word", "ten", REFUSE), ("1e6", "1e6", REFUSE),
                      ("million", "1000000", NOT_RUN), ("float", "2.5", REFUSE)):
    case(f"modes--n={label}", ["modes", *MS, "--n", v, "--json"], exp, fem=True)
for label, v, exp in (("1e-4", "1e-4", REFUSE), ("zero", "0", REFUSE), ("neg", "-1", REFUSE), ("nan", "nan", REFUSE),
                      ("body", "100", REFUSE), ("huge", "1e300", REFUSE), ("inf", "inf", REFUSE),
                      ("0.2", "0.2", REFUSE)):
    case(f"modes--mesh-size-mm={label}", ["modes", "--n", "4", "--mesh-size-mm", v, "--json"], exp, fem=True)
case("modes-height-1e9", ["modes", *MS, "--height-mm", "1e9", "--json"], REFUSE, fem=True)
case("modes-height-1e-4", ["modes", *MS, "--height-mm", "1e-4", "--json"], REFUSE, fem=True)
case("modes-diameter-1e9", ["modes", *MS, "--diameter-mm", "1e9", "--json"], REFUSE, fem=True)
case("modes-order-3", ["modes", *MS, "--order", "3"], REFUSE, fem=True)
case("modes-order-float", ["modes", *MS, "--order", "1.5"], REFUSE, fem=True)
case("modes-resolution-ultra", ["modes", *MS, "--resolution", "ultra"], REFUSE, fem=True)
case("modes-support-magnetic", ["modes", *MS, "--support", "magnetic"], REFUSE, fem=True)
case("modes-backend-banana", ["modes", *MS, "--n", "4", "--backend", "banana", "--json"], REFUSE, fem=True,
     note="--backend is free text")
case("modes-backend-empty", ["modes", *MS, "--n", "4", "--backend", "", "--json"], REFUSE, fem=True)
case("modes-E-zero", ["modes", *MS, "--E-GPa", "0"], REFUSE, fem=True)
case("modes-E-neg", ["modes", *MS, "--E-GPa", "-160"], REFUSE, fem=True)
case("modes-E-nan", ["modes", *MS, "--E-GPa", "nan"], REFUSE, fem=True)
case("modes-E-huge", ["modes", *MS, "--n", "4", "--E-GPa", "1e300", "--json"], ANY, fem=True)
case("modes-nu-half", ["modes", *MS, "--nu", "0.5"], REFUSE, fem=True)
case("modes-nu-minus1", ["modes", *MS, "--nu", "-1"], REFUSE, fem=True)
case("modes-nu-0.4999999", ["modes", *MS, "--n", "4", "--nu", "0.4999999", "--json"], ANY, fem=True)
case("modes-rho-zero", ["modes", *MS, "--rho-kg-m3", "0"], REFUSE, fem=True)
case("modes-rho-tiny", ["modes", *MS, "--n", "4", "--rho-kg-m3", "1e-300", "--json"], ANY, fem=True)
case("modes-glue-thickness-zero", ["modes", *MS, "--support", "glue", "--glue-thickness-um", "0"], REFUSE, fem=True)
case("modes-glue-thickness-neg", ["modes", *MS, "--support", "glue", "--glue-thickness-um", "-5"], REFUSE, fem=True)
case("modes-glue-thickness-1e9", ["modes", *MS, "--n", "4", "--support", "glue", "--glue-thickness-um", "1e9",
                                  "--json"], REFUSE, fem=True, note="a 1 km glue layer")
case("modes-glue-thickness-1e-6", ["modes", *MS, "--n", "4", "--support", "glue", "--glue-thickness-um", "1e-6",
                                   "--json"], ANY, fem=True, note="a 1 pm glue layer")
case("modes-glue-E-zero", ["modes", *MS, "--support", "glue", "--glue-E-GPa", "0"], REFUSE, fem=True)
case("modes-glue-nu-half", ["modes", *MS, "--support", "glue", "--glue-nu", "0.5"], REFUSE, fem=True)
case("modes-glue-rho-neg", ["modes", *MS, "--support", "glue", "--glue-rho-kg-m3", "-1"], REFUSE, fem=True)
case("modes-control", ["modes", *MS, "--n", "4", "--json"], RUN, fem=True)
case("modes-superlu-control", ["modes", *MS, "--n", "4", "--backend", "superlu", "--no-error-estimate", "--json"],
     RUN, fem=True)
case("modes-out-file", ["modes", *MS, "--out", "afile"], REFUSE, prep=("file:afile",), fem=True)
case("modes-out-foreign", ["modes", *MS, "--out", "foreign"], REFUSE, prep=("foreign:foreign",), fem=True)
case("modes-out-empty", ["modes", *MS, "--out", ""], REFUSE, fem=True)
case("modes-out-bad-mesh", ["modes", "--mesh-size-mm", "1e-4", "--out", "m"], REFUSE, fem=True)
case("modes-out-control", ["modes", *MS, "--n", "2", "--no-error-estimate", "--out", "m", "--json"], RUN, fem=True)

# ----------------------------------------------------------------------------- calibrate (FEM)

for label, v, exp in (("1e12", "1e12", REFUSE), ("one", "1", REFUSE), ("zero", "0", REFUSE), ("neg", "-3400", REFUSE),
                      ("nan", "nan", REFUSE), ("inf", "inf", REFUSE), ("word", "ten", REFUSE),
                      ("1e300", "1e300", REFUSE)):
    case(f"calibrate--target-f-Hz={label}", ["calibrate", *MS, "--target-f-Hz", v, "--json"], exp, fem=True)
for label, v, exp in (("zero", "0", REFUSE), ("neg", "-10", REFUSE), ("nan", "nan", REFUSE), ("1e9", "1e9", REFUSE),
                      ("1e-4", "1e-4", REFUSE)):
    case(f"calibrate--diameter-mm={label}", ["calibrate", *MS, "--diameter-mm", v, "--json"], exp, fem=True)
case("calibrate-mesh-1e-4", ["calibrate", "--mesh-size-mm", "1e-4", "--json"], REFUSE, fem=True)
case("calibrate-mesh-larger-than-D", ["calibrate", "--mesh-size-mm", "50", "--json"], REFUSE, fem=True)
case("calibrate-height-option", ["calibrate", "--height-mm", "4"], REFUSE, fem=True)
case("calibrate-control", ["calibrate", *MS, "--target-f-Hz", "3400", "--json"], RUN, fem=True)

# ----------------------------------------------------------------------------- convergence (FEM)

for label, fs, exp in (("zero", ["0"], REFUSE), ("neg", ["-1"], REFUSE), ("nan", ["nan"], REFUSE),
                       ("inf", ["inf"], REFUSE), ("tiny", ["1e-3"], REFUSE), ("huge", ["1e6"], REFUSE),
                       ("word", ["ten"], REFUSE), ("none", [], REFUSE), ("nan-in-list", ["2", "nan", "1"], REFUSE)):
    case(f"convergence--factors={label}", ["convergence", *MS, "--orders", "2", "--factors", *fs, "--json"], exp,
         fem=True)
case("convergence-orders-3", ["convergence", *MS, "--orders", "3"], REFUSE, fem=True)
case("convergence-orders-none", ["convergence", *MS, "--orders"], REFUSE, fem=True)
case("convergence-height-neg", ["convergence", *MS, "--height-mm", "-1"], REFUSE, fem=True)
case("convergence-mesh-1e-4", ["convergence", "--mesh-size-mm", "1e-4"], REFUSE, fem=True)
case("convergence-out-file", ["convergence", *MS, "--out", "afile"], REFUSE, prep=("file:afile",), fem=True)
case("convergence-control", ["convergence", *MS, "--orders", "2", "--factors", "2", "1.5", "--json"], RUN, fem=True)

# ----------------------------------------------------------------------------- compliance (FEM)

case("compliance-patch-no-radius", ["compliance", *MS, "--definition", "patch"], REFUSE, fem=True)
for label, v, exp in (("zero", "0", REFUSE), ("neg", "-1", REFUSE), ("D/2", "5", REFUSE), ("1e9", "1e9", REFUSE),
                      ("nan", "nan", REFUSE), ("1e-9", "1e-9", REFUSE)):
    case(f"compliance--patch-radius-mm={label}",
         ["compliance", *MS, "--definition", "patch", "--patch-radius-mm", v, "--json"], exp, fem=True)
case("compliance-definition-cube", ["compliance", *MS, "--definition", "cube"], REFUSE, fem=True)
for label, fs, exp in (("neg", ["-1"], REFUSE), ("nan", ["nan"], REFUSE), ("inf", ["inf"], REFUSE),
                       ("1e12", ["1e12"], REFUSE), ("word", ["ten"], REFUSE), ("none", [], REFUSE),
                       ("zero", ["0"], ANY), ("mixed-nan", ["100", "nan"], REFUSE)):
    case(f"compliance--f-Hz={label}", ["compliance", *MS, "--f-Hz", *fs, "--json"], exp, fem=True)
case("compliance-control", ["compliance", *MS, "--json"], RUN, fem=True)
case("compliance-dynamic-control", ["compliance", *MS, "--f-Hz", "100", "1000", "--json"], RUN, fem=True)
case("compliance-radius-without-patch", ["compliance", *MS, "--patch-radius-mm", "1", "--json"], ANY, fem=True,
     note="a patch radius with the face definition is an unused input")

# ----------------------------------------------------------------------------- coupled (FEM)

for label, v, exp in (("2", "2", REFUSE), ("0", "0", REFUSE), ("neg", "-1", REFUSE), ("10M", "10000000", REFUSE),
                      ("1e7", "1e7", REFUSE)):
    case(f"coupled--nk={label}", ["coupled", *MS, "--nk", v, "--json"], exp, fem=True)
for label, v, exp in (("0", "0", REFUSE), ("neg", "-1", REFUSE), ("100000", "100000", NOT_RUN),
                      ("word", "ten", REFUSE)):
    case(f"coupled--n-modes={label}", ["coupled", *MS, "--nk", "5", "--n-modes", v, "--json"], exp, fem=True)
for label, v, exp in (("1", "1", REFUSE), ("0", "0", REFUSE), ("nan", "nan", REFUSE), ("inf", "inf", REFUSE),
                      ("1e12", "1e12", REFUSE), ("neg", "-2", REFUSE)):
    case(f"coupled--cutoff-factor={label}", ["coupled", *MS, "--nk", "5", "--cutoff-factor", v, "--json"], exp,
         fem=True)
case("coupled-plane-nowhere", ["coupled", *MS, "--plane", "nowhere"], REFUSE, fem=True)
case("coupled-two-magnet-moduli", ["coupled", *MS, "--nk", "5", "--magnet-E-GPa", "100", "--E-GPa", "200"],
     REFUSE, fem=True)
case("coupled-two-magnet-nus", ["coupled", *MS, "--nk", "5", "--magnet-nu", "0.2", "--nu", "0.3"], REFUSE, fem=True)
case("coupled-KtS-and-eta2", ["coupled", *MS, "--nk", "5", "--Kt-S-N-per-m", "1e6", "--eta2", "0.3"], REFUSE,
     fem=True)
case("coupled-height-aspect", ["coupled", *MS, "--nk", "5", "--height-mm", "1e9"], REFUSE, fem=True)
case("coupled-bead-diameter-neg", ["coupled", *MS, "--nk", "5", "--bead-diameter-mm", "-15"], REFUSE, fem=True)
case("coupled-F-huge", ["coupled", *MS, "--nk", "5", "--F-N", "1e300", "--json"], NOT_RUN, fem=True,
     note="a 1e300 N contact: bands far above anything a magnet can be solved to")
case("coupled-control", ["coupled", *MS, "--nk", "5", "--json"], RUN, fem=True)

# ----------------------------------------------------------------------------- complex-bands (rigid: no FEM)

for label, rng, exp in (("lo>hi", ["1000", "100", "10"], REFUSE), ("lo=hi", ["100", "100", "10"], REFUSE),
                        ("lo=0", ["0", "1000", "10"], REFUSE), ("lo-neg", ["-5", "100", "10"], REFUSE),
                        ("n=0", ["100", "1000", "0"], REFUSE), ("n-neg", ["100", "1000", "-1"], REFUSE),
                        ("n=1e8", ["100", "1000", "1e8"], REFUSE), ("n-nan", ["100", "1000", "nan"], REFUSE),
                        ("n-inf", ["100", "1000", "inf"], REFUSE), ("lo-nan", ["nan", "1000", "10"], REFUSE),
                        ("hi-inf", ["100", "inf", "10"], REFUSE), ("hi-nan", ["100", "nan", "10"], REFUSE),
                        ("n-frac", ["100", "1000", "2.5"], ANY), ("two-values", ["100", "1000"], REFUSE),
                        ("hi-1e300", ["100", "1e300", "5"], ANY), ("word", ["100", "ten", "10"], REFUSE)):
    case(f"complex-bands--f-range-Hz={label}", ["complex-bands", "--f-range-Hz", *rng, "--json"], exp)
for label, fs, exp in (("neg", ["-100"], REFUSE), ("nan", ["nan"], REFUSE), ("inf", ["inf"], REFUSE),
                       ("zero", ["0"], ANY), ("huge", ["1e300"], ANY), ("none", [], REFUSE), ("word", ["ten"], REFUSE)):
    case(f"complex-bands--f-Hz={label}", ["complex-bands", "--f-Hz", *fs, "--json"], exp)
case("complex-bands-f-and-range", ["complex-bands", "--f-Hz", "1000", "--f-range-Hz", "100", "200", "3", "--json"],
     ANY, note="two frequency specifications: one is silently ignored")
case("complex-bands-substrate-plastic", ["complex-bands", "--substrate", "plastic"], REFUSE)
case("complex-bands-control", ["complex-bands", "--f-range-Hz", "100", "5000", "20", "--json"], RUN)
case("complex-bands-rigid-bad-height", ["complex-bands", "--height-mm", "-1", "--f-Hz", "1000", "--json"], REFUSE, note="an invalid magnet option the rigid substrate does not use")
case("complex-bands-rigid-bad-mesh", ["complex-bands", "--mesh-size-mm", "nan", "--f-Hz", "1000", "--json"], REFUSE)
case("complex-bands-fem-control", ["complex-bands", *MS, "--substrate", "fem", "--f-Hz", "1000", "--json"], RUN,
     fem=True)
case("complex-bands-fem-1e12", ["complex-bands", *MS, "--substrate", "fem", "--f-Hz", "1e12", "--json"], REFUSE,
     fem=True, note="modes up to 2.5e12 Hz")
case("complex-bands-fem-mesh-1e-4", ["complex-bands", "--substrate", "fem", "--mesh-size-mm", "1e-4", "--f-Hz",
                                     "1000"], REFUSE, fem=True)
case("complex-bands-fem-height-neg", ["complex-bands", *MS, "--substrate", "fem", "--height-mm", "-4"], REFUSE,
     fem=True)
case("complex-bands-fem-two-moduli", ["complex-bands", *MS, "--substrate", "fem", "--magnet-E-GPa", "100",
                                      "--E-GPa", "200"], REFUSE, fem=True)
case("complex-bands-out-foreign", ["complex-bands", "--out", "foreign"], REFUSE, prep=("foreign:foreign",))

# ----------------------------------------------------------------------------- chain (rigid: no FEM)

for label, v, exp in (("0", "0", REFUSE), ("neg", "-1", REFUSE), ("1e6", "1e6", REFUSE),
                      ("million", "1000000", REFUSE), ("5000", "5000", REFUSE), ("float", "2.5", REFUSE),
                      ("one", "1", ANY), ("word", "ten", REFUSE)):
    case(f"chain--beads={label}", ["chain", "--beads", v, "--f-range-Hz", "100", "15000", "50", "--json"], exp)
case("chain--beads=500-default-frequencies", ["chain", "--beads", "500", "--json"], REFUSE,
     note="3000 unknowns at 1500 frequencies: the size guard's own estimate is 6750 s")
case("chain-drive-w", ["chain", "--drive", "w"], REFUSE)
case("chain-drive-kind-push", ["chain", "--drive-kind", "push"], REFUSE)
for label, v, exp in (("neg", "-0.1", REFUSE), ("nan", "nan", REFUSE), ("inf", "inf", REFUSE), ("huge", "1e300", ANY),
                      ("zero", "0", ANY), ("word", "ten", REFUSE)):
    case(f"chain--loss-factor={label}", ["chain", "--beads", "5", "--loss-factor", v, "--f-range-Hz", "100", "15000",
                                         "50", "--json"], exp)
for label, rng, exp in (("n=1e8", ["100", "1000", "1e8"], REFUSE), ("lo>hi", ["1000", "100", "10"], REFUSE),
                        ("nan", ["nan", "1000", "10"], REFUSE), ("hi-inf", ["100", "inf", "10"], REFUSE),
                        ("n-inf", ["100", "1000", "inf"], REFUSE)):
    case(f"chain--f-range-Hz={label}", ["chain", "--beads", "5", "--f-range-Hz", *rng, "--json"], exp)
case("chain-f-Hz-neg", ["chain", "--beads", "5", "--f-Hz", "-100", "--json"], REFUSE)
case("chain-f-Hz-nan", ["chain", "--beads", "5", "--f-Hz", "nan", "--json"], REFUSE)
case("chain-f-Hz-zero", ["chain", "--beads", "5", "--f-Hz", "0", "--json"], ANY)
case("chain-control", ["chain", "--beads", "5", "--f-range-Hz", "100", "15000", "50", "--json"], RUN)
case("chain-displacement-control", ["chain", "--beads", "5", "--drive", "y", "--drive-kind", "displacement",
                                    "--f-range-Hz", "100", "15000", "50", "--json"], RUN)
case("chain-beads-60", ["chain", "--beads", "60", "--f-range-Hz", "100", "15000", "100", "--json"], ANY)
case("chain-out-control", ["chain", "--beads", "5", "--f-range-Hz", "100", "15000", "50", "--out", "c", "--json"],
     RUN)
case("chain-out-under-file", ["chain", "--out", "afile/c"], REFUSE, prep=("file:afile",))
case("chain-fem-control", ["chain", *MS, "--substrate", "fem", "--beads", "5", "--f-range-Hz", "100", "5000", "10",
                           "--json"], RUN, fem=True)
case("chain-fem-1e12", ["chain", *MS, "--substrate", "fem", "--beads", "5", "--f-Hz", "1e12", "--json"], REFUSE,
     fem=True, note="modes up to 2.5e12 Hz")
case("chain-fem-aspect", ["chain", *MS, "--substrate", "fem", "--height-mm", "1e9"], REFUSE, fem=True)

# ----------------------------------------------------------------------------- substrate (FEM)

case("substrate-value-without-KtS", ["substrate", *MS, "--shear-model", "value", "--json"], REFUSE, fem=True)
case("substrate-value-control", ["substrate", *MS, "--shear-model", "value", "--Kt-S-N-per-m", "1e6", "--json"],
     RUN, fem=True)
case("substrate-rough-lambda-zero", ["substrate", *MS, "--shear-model", "rough", "--lambda-um", "0"], REFUSE, fem=True)
case("substrate-height-neg", ["substrate", *MS, "--height-mm", "-1"], REFUSE, fem=True)
case("substrate-mesh-1e-4", ["substrate", "--mesh-size-mm", "1e-4"], REFUSE, fem=True)
case("substrate-F-zero", ["substrate", *MS, "--F-N", "0"], REFUSE, fem=True)
case("substrate-F-neg", ["substrate", *MS, "--F-N", "-1"], REFUSE, fem=True)
case("substrate-F-nan", ["substrate", *MS, "--F-N", "nan"], REFUSE, fem=True)
case("substrate-two-moduli", ["substrate", *MS, "--magnet-E-GPa", "100", "--E-GPa", "200"], REFUSE, fem=True)
case("substrate-two-nus", ["substrate", *MS, "--magnet-nu", "0.2", "--nu", "0.3"], REFUSE, fem=True)
case("substrate-backend-nope", ["substrate", *MS, "--backend", "nope", "--json"], REFUSE, fem=True)
case("substrate-KtS-and-eta2", ["substrate", *MS, "--Kt-S-N-per-m", "1e6", "--eta2", "0.3"], REFUSE, fem=True)
case("substrate-control", ["substrate", *MS, "--json"], RUN, fem=True)
case("substrate-out-foreign", ["substrate", *MS, "--out", "foreign"], REFUSE, prep=("foreign:foreign",), fem=True)

# ----------------------------------------------------------------------------- table (FEM)

_TB = ["table", *MS, "--workers", "1", "--heights-mm", "4", "--f-Hz", "0"]
case("table-no-out", ["table", *MS, "--workers", "1"], REFUSE, fem=True)
case("table-out-file", [*_TB, "--out", "afile"], REFUSE, prep=("file:afile",), fem=True)
case("table-out-empty", [*_TB, "--out", ""], REFUSE, fem=True)
case("table-out-foreign", [*_TB, "--out", "foreign"], REFUSE, prep=("foreign:foreign",), fem=True)
for label, v, exp in (("0", "0", REFUSE), ("neg", "-1", REFUSE), ("word", "two", REFUSE)):
    case(f"table--workers={label}", ["table", *MS, "--heights-mm", "4", "--f-Hz", "0", "--out", "t", "--workers", v],
         exp, fem=True)
for opt in ("--diameters-mm", "--heights-mm", "--forces-N"):
    for label, v, exp in (("zero", "0", REFUSE), ("neg", "-1", REFUSE), ("nan", "nan", REFUSE), ("inf", "inf", REFUSE)):
        argv = [a for a in _TB]
        if opt == "--heights-mm":
            argv = ["table", *MS, "--workers", "1", "--f-Hz", "0"]
        case(f"table{opt}={label}", [*argv, opt, v, "--out", "t", "--json"], exp, fem=True)
case("table-heights-1e9", ["table", *MS, "--workers", "1", "--f-Hz", "0", "--heights-mm", "1e9", "--out", "t"],
     REFUSE, fem=True, note="H/D = 1e8")
case("table-heights-1e-4", ["table", *MS, "--workers", "1", "--f-Hz", "0", "--heights-mm", "1e-4", "--out", "t"],
     REFUSE, fem=True)
case("table-mesh-1e-4", ["table", "--workers", "1", "--heights-mm", "4", "--f-Hz", "0", "--mesh-size-mm", "1e-4",
                         "--out", "t"], REFUSE, fem=True)
case("table-mesh-larger-than-body", ["table", "--workers", "1", "--heights-mm", "4", "--f-Hz", "0",
                                     "--mesh-size-mm", "100", "--out", "t"], REFUSE, fem=True)
case("table-shear-value-without-KtS", [*_TB, "--shear-models", "value", "--out", "t"], REFUSE, fem=True)
case("table-shear-bogus", [*_TB, "--shear-models", "bogus", "--out", "t"], REFUSE, fem=True)
for label, rng, exp in (("lo>hi", ["100", "10", "5"], REFUSE), ("n=1", ["0", "1000", "1"], REFUSE),
                        ("n=1e8", ["0", "1000", "1e8"], REFUSE), ("hi-inf", ["0", "inf", "3"], REFUSE),
                        ("n-nan", ["0", "1000", "nan"], REFUSE), ("lo-neg", ["-10", "1000", "3"], REFUSE)):
    case(f"table--f-range-Hz={label}", ["table", *MS, "--workers", "1", "--heights-mm", "4", "--f-range-Hz", *rng,
                                        "--out", "t", "--json"], exp, fem=True)
for label, v, exp in (("neg", "-5", REFUSE), ("nan", "nan", REFUSE), ("inf", "inf", REFUSE), ("1e12", "1e12", REFUSE)):
    case(f"table--f-Hz={label}", ["table", *MS, "--workers", "1", "--heights-mm", "4", "--f-Hz", v, "--out", "t",
                                  "--json"], exp, fem=True)
for label, v, exp in (("zero", "0", REFUSE), ("nan", "nan", REFUSE), ("neg", "-1", REFUSE)):
    case(f"table--scheduler-timeout-s={label}", [*_TB, "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout-s", v,
                                                 "--out", "t"], exp, fem=True)
case("table-scheduler-unreachable", [*_TB, "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout-s", "2",
                                     "--out", "t", "--json"], NOT_RUN, fem=True)
case("table-scheduler-garbage", [*_TB, "--scheduler", "not an address", "--scheduler-timeout-s", "2", "--out", "t",
                                 "--json"], NOT_RUN, fem=True)
case("table-control", [*_TB, "--out", "t", "--json"], RUN, fem=True)

# ----------------------------------------------------------------------------- force, force-table (magnetostatic FEM)

_F = ["force", "--diameter-mm", "10", "--height-mm", "4"]
case("force-missing-diameter", ["force", "--height-mm", "4"], REFUSE)
case("force-missing-height", ["force", "--diameter-mm", "10"], REFUSE)
for opt, other in (("--diameter-mm", ["--height-mm", "4"]), ("--height-mm", ["--diameter-mm", "10"])):
    for label, v in (("neg", "-1"), ("zero", "0"), ("nan", "nan"), ("inf", "inf"), ("word", "ten"), ("1e9", "1e9"),
                     ("1e-9", "1e-9")):
        case(f"force{opt}={label}", ["force", *other, opt, v, "--json"], REFUSE, fem=True)
for label, v, exp in (("nan", "nan", REFUSE), ("word", "ten", REFUSE), ("zero", "0", ANY), ("neg", "-1.37", ANY),
                      ("huge", "1e6", ANY)):
    case(f"force--Br-T={label}", [*_F, "--Br-T", v, "--json"], exp, fem=True)
for label, v, exp in (("zero", "0", REFUSE), ("neg", "-1", REFUSE), ("nan", "nan", REFUSE), ("half", "0.5", ANY)):
    case(f"force--recoil-mu={label}", [*_F, "--recoil-mu", v, "--json"], exp, fem=True)
for label, v, exp in (("one", "1", REFUSE), ("half", "0.5", REFUSE), ("nan", "nan", REFUSE), ("huge", "1e300", ANY)):
    case(f"force--bead-mu-r={label}", [*_F, "--bead-mu-r", v, "--json"], exp, fem=True)
case("force-bead-mu-r-and-bh", [*_F, "--bead-mu-r", "100", "--bead-bh", "steel-440C"], REFUSE, fem=True)
case("force-bead-bh-iron", [*_F, "--bead-bh", "iron"], REFUSE, fem=True)
for label, v, exp in (("zero", "0", REFUSE), ("neg", "-15", REFUSE), ("1e-9", "1e-9", NOT_RUN)):
    case(f"force--bead-diameter-mm={label}", [*_F, "--bead-diameter-mm", v, "--json"], exp, fem=True)
for label, v, exp in (("neg", "-1", REFUSE), ("nan", "nan", REFUSE), ("1e9", "1e9", ANY), ("tiny", "1e-300", ANY)):
    case(f"force--gap-um={label}", [*_F, "--gap-um", v, "--json"], exp, fem=True)
case("force-out-file", [*_F, "--out", "afile"], REFUSE, prep=("file:afile",), fem=True)
case("force-control", [*_F, "--json"], RUN, fem=True)
_FT = ["force-table", "--level", "2", "--workers", "1", "--out", "ft"]
case("force-table-missing-heights", ["force-table", "--diameters-mm", "10"], REFUSE)
for opt, other in (("--diameters-mm", ["--heights-mm", "4"]), ("--heights-mm", ["--diameters-mm", "10"])):
    for label, v in (("zero", "0"), ("nan", "nan"), ("inf", "inf"), ("neg", "-1"), ("1e9", "1e9")):
        case(f"force-table{opt}={label}", [*_FT, *other, opt, v, "--json"], REFUSE, fem=True)
for label, v, exp in (("zero", "0", REFUSE), ("neg", "-1", REFUSE), ("nan", "nan", REFUSE), ("tiny", "1e-3", REFUSE),
                      ("huge", "1e6", NOT_RUN)):
    case(f"force-table--level={label}", ["force-table", "--workers", "1", "--diameters-mm", "10", "--heights-mm", "4",
                                         "--level", v, "--out", "ft", "--json"], exp, fem=True)
case("force-table--workers=0", ["force-table", "--diameters-mm", "10", "--heights-mm", "4", "--workers", "0",
                                "--out", "ft"], REFUSE)
case("force-table-no-out", ["force-table", "--diameters-mm", "10", "--heights-mm", "4"], REFUSE)
case("force-table-out-foreign", ["force-table", "--level", "2", "--workers", "1", "--diameters-mm", "10",
                                 "--heights-mm", "4", "--out", "foreign"], REFUSE, prep=("foreign:foreign",), fem=True)
case("force-table-control", [*_FT, "--diameters-mm", "10", "--heights-mm", "4", "--json"], RUN, fem=True)

# ----------------------------------------------------------------------------- array-force, array-force-table

_AF = ["array-force", "--diameter-mm", "10", "--height-mm", "42.94"]
case("array-force-missing-height", ["array-force", "--diameter-mm", "10"], REFUSE)
for opt in ("--diameter-mm", "--height-mm"):
    for label, v in (("neg", "-1"), ("zero", "0"), ("nan", "nan"), ("inf", "inf"), ("word", "ten")):
        argv = [a if a != "10" or opt != "--diameter-mm" else v for a in _AF] if opt == "--diameter-mm" else \
            [a if a != "42.94" else v for a in _AF]
        case(f"array-force{opt}={label}", [*argv, "--json"], REFUSE)
case("array-force--diameter-mm=pitch", [*_AF[:2], "16", *_AF[3:], "--json"], REFUSE, note="wider than the pitch")
for label, v in (("zero", "0"), ("neg", "-3"), ("word", "five"), ("float", "2.5"), ("huge", "1000000")):
    case(f"array-force--beads={label}", [*_AF, "--beads", v, "--json"], REFUSE)
for label, v in (("neg", "-1"), ("nan", "nan")):
    case(f"array-force--gap-um={label}", [*_AF, "--gap-um", v, "--json"], REFUSE)
case("array-force--polarity=north", [*_AF, "--polarity", "north"], REFUSE)
case("array-force-bead-bh-iron", [*_AF, "--bead-bh", "iron"], REFUSE)
case("array-force-out-foreign", [*_AF, "--out", "foreign"], REFUSE, prep=("foreign:foreign",))
_AT = ["array-force-table", "--diameters-mm", "8", "--heights-mm", "4", "--out", "at"]
case("array-force-table-no-out", _AT[:-2], REFUSE)
case("array-force-table--beads=0", [*_AT, "--beads", "0"], REFUSE)
case("array-force-table--polarities=north", [*_AT, "--polarities", "north"], REFUSE)
case("array-force-table--diameters-mm=pitch", ["array-force-table", "--diameters-mm", "16", "--heights-mm", "4",
                                               "--out", "at"], REFUSE)
case("array-force-table--level=1e-300", [*_AT, "--level", "1e-300"], REFUSE)
case("array-force-table--scheduler-timeout-s=0", [*_AT, "--scheduler-timeout-s", "0"], REFUSE)
case("array-force-table-scheduler-unreachable", [*_AT, "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout-s",
                                                 "1", "--beads", "1", "--level", "3"], REFUSE, fem=True)
case("array-force-table-too-big", ["array-force-table", "--diameters-mm", *[str(5 + 0.5 * i) for i in range(12)],
                                   "--heights-mm", *[str(4 + i) for i in range(10)], "--out", "at"], REFUSE,
     note="240 entries: over the time budget")

# ----------------------------------------------------------------------------- trust: files that are not what they say

case("modes-mesh-gmsh-script", ["modes", "--mesh", "script.msh"], REFUSE,
     prep=("text:script.msh:System \"touch pwned\";",), note="must never run: gmsh's .geo parser")
case("modes-mesh-geo-as-vtu", ["modes", "--mesh", "script.vtu"], REFUSE, prep=("text:script.vtu:Exit;",))
case("modes-mesh-dev-zero", ["modes", "--mesh", "/dev/zero"], REFUSE)
case("run-scene-dev-urandom", ["run", "/dev/urandom", "--dry-run"], REFUSE)
case("run-scene-fifo", ["run", "pipe.toml", "--dry-run"], REFUSE, prep=("fifo:pipe.toml",))
case("run-spectrum-escapes", ["run", "{scene}", "--dry-run"], REFUSE,
     scene="[study]\ncompute = [\"hypothesis\"]\n[beads]\ndiameter_mm = 15.875\n[contacts]\nF0_N = 4.0\n"
           "F_N = 10.0\n[[magnets]]\nname = \"tall\"\ndiameter_mm = 10\nheight_mm = 42.94\n[[observed]]\n"
           "kind = \"spectrum\"\nmagnet = \"tall\"\nbeads = [5]\nfile = \"../../../../etc/passwd\"\n")
case("stiffness-out-prev-with-notes", ["stiffness", "--out", "prev", "--json"], RUN, prep=("prev:prev",
                                                                                          "text:prev/notes.txt:mine"))

# ----------------------------------------------------------------------------- run: options

case("run-scene-missing", ["run", "nonexistent.toml", "--json"], REFUSE)
case("run-scene-is-dir", ["run", "{scene}", "--json"], REFUSE, prep=("empty:scene.toml",))
case("run-two-scenes", ["run", "a.toml", "b.toml"], REFUSE)
for label, v, exp in (("0", "0", REFUSE), ("neg", "-1", REFUSE), ("word", "ten", REFUSE), ("float", "1.5", REFUSE)):
    case(f"run--workers={label}", ["run", "{scenes}/rigid.toml", "--workers", v, "--out", "r"], exp)
case("run-out-file", ["run", "{scenes}/rigid.toml", "--out", "afile"], REFUSE, prep=("file:afile",))
case("run-out-under-file", ["run", "{scenes}/rigid.toml", "--out", "afile/r"], REFUSE, prep=("file:afile",))
case("run-out-empty", ["run", "{scenes}/rigid.toml", "--out", ""], REFUSE)
case("run-out-foreign", ["run", "{scenes}/rigid.toml", "--out", "foreign"], REFUSE, prep=("foreign:foreign",))
case("run-out-dot", ["run", "{scenes}/rigid.toml", "--out", "."], REFUSE)
case("run-out-is-scene", ["run", "{scene}", "--out", "{scene}"], REFUSE,
     scene="[study]\ncompute = [\"stiffness\"]\n[beads]\ndiameter_mm = 15.875\n[contacts]\nF0_N = 4.0\nF_N = 10.0\n")
case("run-out-default-foreign", ["run", "{scenes}/rigid.toml"], REFUSE, prep=("foreign:femgran-out",))
case("run-unknown-option", ["run", "--fast"], REFUSE)
case("run-rigid-control", ["run", "{scenes}/rigid.toml", "--json", "--out", "r", "--workers", "1"], RUN)
case("run-rigid-text-control", ["run", "{scenes}/rigid.toml", "--out", "r", "--workers", "1"], RUN)
case("run-rigid-out-prev", ["run", "{scenes}/rigid.toml", "--json", "--out", "prev", "--workers", "1"], RUN,
     prep=("prev:prev",))
case("run-paper-dry-run", ["run", "--dry-run", "--json"], RUN)
case("run-dry-run-bad-workers", ["run", "--dry-run", "--workers", "0"], REFUSE)

# ----------------------------------------------------------------------------- run: malformed scenes

_BASE = """[study]
compute = ["stiffness", "dispersion"]
planes = ["sagittal"]
nk = 11

[beads]
diameter_mm = 15.875

[contacts]
F0_N = 4.0
F_N = 10.0
"""
_MAGNET = """
[[magnets]]
name = "m"
diameter_mm = 10.0
height_mm = 4.0
"""


def _scene(name, text, expect=REFUSE, **kw):
    case(f"scene-{name}", ["run", "{scene}", "--json", "--out", "o", "--workers", "1"], expect, scene=text,
         fem=kw.pop("fem", False), **kw)


def _sub(old, new, text=_BASE):
    if old not in text:
        raise RuntimeError(f"{old!r} not in the base scene")
    return text.replace(old, new, 1)


_FEM_BASE = _sub('compute = ["stiffness", "dispersion"]', 'compute = ["magnet-modes"]') + _MAGNET
_scene("control", _BASE, RUN)
_scene("invalid-toml-unclosed", "[study\ncompute = [\"dispersion\"]\n")
_scene("invalid-toml-bare-word", _sub('["stiffness", "dispersion"]', "[dispersion]"))
_scene("invalid-toml-duplicate-key", _sub("F_N = 10.0", "F_N = 10.0\nF_N = 11.0"))
_scene("empty-file", "")
_scene("binary-garbage", b"\x00\xff\xfe\x89PNG\r\n\x1a\n\x00\x00")
_scene("latin1-bytes", _BASE.encode() + b"# caf\xe9\n")
_scene("utf8-bom", "\ufeff" + _BASE)
_scene("unknown-table", _BASE + "\n[foo]\nbar = 1\n")
_scene("unknown-key", _sub("nk = 11", "nk = 11\ncolour = \"red\""))
_scene("unknown-key-in-beads", _sub("diameter_mm = 15.875", "diameter_mm = 15.875\nradius_mm = 7.9"))
_scene("key-without-unit", _sub("diameter_mm = 15.875", "diameter = 15.875"))
_scene("key-wrong-unit", _sub("diameter_mm = 15.875", "diameter_in = 0.625"))
_scene("force-without-unit", _sub("F0_N = 4.0", "F0 = 4.0"))
_scene("wrong-type-string", _sub("F0_N = 4.0", 'F0_N = "four"'))
_scene("wrong-type-bool", _sub("nk = 11", "nk = true"))
_scene("wrong-type-float-nk", _sub("nk = 11", "nk = 11.5"))
_scene("wrong-type-table", _sub("F0_N = 4.0", "F0_N = { value = 4 }"))
_scene("wrong-type-date", _sub("F0_N = 4.0", "F0_N = 1979-05-27"))
_scene("study-is-array", _BASE.replace("[study]", "[[study]]"))
_scene("compute-is-string", _sub('["stiffness", "dispersion"]', '"dispersion"'))
_scene("negative-diameter", _sub("diameter_mm = 15.875", "diameter_mm = -15.875"))
_scene("zero-force", _sub("F_N = 10.0", "F_N = 0"))
_scene("nan-force", _sub("F0_N = 4.0", "F0_N = nan"))
_scene("inf-force", _sub("F_N = 10.0", "F_N = inf"))
_scene("huge-force", _sub("F_N = 10.0", "F_N = 1e300"), ANY)
_scene("huge-int-force", _sub("F_N = 10.0", "F_N = 99999999999999999999999999999999999999"), ANY)
_scene("nu-out-of-range", _sub("diameter_mm = 15.875", "diameter_mm = 15.875\nnu = 0.7"))
_scene("E-zero", _sub("diameter_mm = 15.875", "diameter_mm = 15.875\nE_GPa = 0"))
_scene("rho-nan", _sub("diameter_mm = 15.875", "diameter_mm = 15.875\nrho_kg_m3 = nan"))
_scene("material-unknown", _sub("diameter_mm = 15.875", 'diameter_mm = 15.875\nmaterial = "unobtainium"'))
_scene("p-zero", _sub("diameter_mm = 15.875", "diameter_mm = 15.875\np = 0"))
_scene("verdict-tolerance-2", _sub("nk = 11", "nk = 11\nverdict_tolerance = 2"))
_scene("measured-gap-zero", _sub("nk = 11", "nk = 11\nmeasured_gap_edge_Hz = 0"))
_scene("nk-huge", _sub("nk = 11", "nk = 1000000000"))
_scene("nk-2", _sub("nk = 11", "nk = 2"))
_scene("nk-neg", _sub("nk = 11", "nk = -5"))
_scene("nk-max", _sub("nk = 11", "nk = 100000"), ANY, note="the largest nk a scene allows")
_scene("f-range-lo>hi", _sub("nk = 11", "nk = 11\nf_range_Hz = [1000.0, 100.0]"))
_scene("f-range-one-value", _sub("nk = 11", "nk = 11\nf_range_Hz = [100.0]"))
_scene("f-range-zero-lo", _sub("nk = 11", "nk = 11\nf_range_Hz = [0.0, 100.0]"))
_scene("f-range-nan", _sub("nk = 11", "nk = 11\nf_range_Hz = [100.0, nan]"))
_scene("f-range-inf", _sub("nk = 11", "nk = 11\nf_range_Hz = [100.0, inf]"))
_scene("n-frequencies-huge", _sub('compute = ["stiffness", "dispersion"]', 'compute = ["complex-bands"]')
       .replace("nk = 11", "n_frequencies = 100000000"))
_scene("n-frequencies-1", _sub("nk = 11", "nk = 11\nn_frequencies = 1"))
_scene("planes-vertical", _sub('planes = ["sagittal"]', 'planes = ["vertical"]'))
_scene("planes-empty", _sub('planes = ["sagittal"]', "planes = []"))
_scene("planes-repeated", _sub('planes = ["sagittal"]', 'planes = ["sagittal", "sagittal"]'))
_scene("compute-empty", _sub('["stiffness", "dispersion"]', "[]"))
_scene("compute-unknown-item", _sub('["stiffness", "dispersion"]', '["everything"]'))
_scene("compute-missing", _sub('compute = ["stiffness", "dispersion"]\n', ""))
_scene("missing-study", "[beads]\ndiameter_mm = 15.875\n\n[contacts]\nF0_N = 4.0\nF_N = 10.0\n")
_scene("missing-beads", _BASE.replace("[beads]\ndiameter_mm = 15.875\n", ""))
_scene("missing-contacts", _BASE.split("[contacts]")[0])
_scene("missing-bead-diameter", _sub("diameter_mm = 15.875", "p = 2.5"))
_scene("drive-outside-planes", _sub('["stiffness", "dispersion"]', '["chain-spectrum"]') + '\n[chain]\ndrive = "z"\n')
_scene("drive-unknown", _BASE + '\n[chain]\ndrive = "w"\n')
_scene("drive-kind-push", _BASE + '\n[chain]\ndrive_kind = "push"\n')
_scene("chain-beads-zero", _BASE + "\n[chain]\nbeads = [0]\n")
_scene("chain-beads-float", _BASE + "\n[chain]\nbeads = [5.5]\n")
_scene("chain-beads-huge", _sub('["stiffness", "dispersion"]', '["chain-spectrum"]') + "\n[chain]\nbeads = [1000000]\n",
       note="6e6 unknowns per frequency: the CLI's size guard refuses --beads 1000000")
_scene("chain-beads-1500", _sub('["stiffness", "dispersion"]', '["chain-spectrum"]') + "\n[chain]\nbeads = [1500]\n",
       note="9000 unknowns x 1500 frequencies: the CLI's size guard refuses --beads 500")
_scene("loss-factor-neg", _BASE + "\n[chain]\nloss_factor = -0.1\n")
_scene("shear-value-without-KtS", _sub("F_N = 10.0", 'F_N = 10.0\nshear_model = "value"'))
_scene("shear-model-unknown", _sub("F_N = 10.0", 'F_N = 10.0\nshear_model = "sticky"'))
_scene("hypothesis-horizontal-only", _sub('compute = ["stiffness", "dispersion"]', 'compute = ["hypothesis"]')
       .replace('planes = ["sagittal"]', 'planes = ["horizontal"]') + _MAGNET)
_scene("duplicate-magnet-names", _FEM_BASE + _MAGNET)
_scene("magnet-name-path", _FEM_BASE.replace('name = "m"', 'name = "../evil"'))
_scene("magnet-name-empty", _FEM_BASE.replace('name = "m"', 'name = ""'))
_scene("magnet-name-long", _sub('compute = ["stiffness", "dispersion"]', 'compute = ["coupled-dispersion"]')
       + _MAGNET.replace('name = "m"', f'name = "{"m" * 300}"'), NOT_RUN, fem=True,
       note="a 300-character magnet name names the file coupled_<name>.csv")
_scene("magnets-plain-table", _sub('compute = ["stiffness", "dispersion"]', 'compute = ["magnet-modes"]')
       + _MAGNET.replace("[[magnets]]", "[magnets]"))
_scene("fem-item-without-magnets", _sub('compute = ["stiffness", "dispersion"]', 'compute = ["magnet-modes"]'))
_scene("magnet-missing-height", _FEM_BASE.replace("height_mm = 4.0\n", ""))
_scene("magnet-height-without-unit", _FEM_BASE.replace("height_mm = 4.0", "height = 4.0"))
_scene("magnet-height-neg", _FEM_BASE.replace("height_mm = 4.0", "height_mm = -4.0"))
_scene("magnet-height-1e9", _FEM_BASE.replace("height_mm = 4.0", "height_mm = 1e9"), fem=True,
       note="H/D = 1e8: the CLI refuses H/D outside [0.05, 30]")
_scene("magnet-diameter-1e-6", _FEM_BASE.replace("diameter_mm = 10.0", "diameter_mm = 1e-6"), fem=True,
       note="H/D = 4e6")
_scene("magnet-support-unknown", _FEM_BASE.replace("height_mm = 4.0", 'height_mm = 4.0\nsupport = "bolted"'))
_scene("magnet-glue-zero", _FEM_BASE.replace("height_mm = 4.0", 'height_mm = 4.0\nsupport = "glue"\n'
                                                                 "glue_thickness_um = 0"))
_scene("magnet-glue-1e9", _FEM_BASE.replace("height_mm = 4.0", 'height_mm = 4.0\nsupport = "glue"\n'
                                                                "glue_thickness_um = 1e9"), fem=True,
       note="a 1 km glue layer")
_scene("magnet-paper-f-neg", _FEM_BASE.replace("height_mm = 4.0", "height_mm = 4.0\npaper_f_flex1_Hz = -5"))
_scene("mesh-order-3", _FEM_BASE + "\n[mesh]\norder = 3\n")
_scene("mesh-backend-cuda", _FEM_BASE + '\n[mesh]\nbackend = "cuda"\n')
_scene("mesh-cutoff-1", _FEM_BASE + "\n[mesh]\ncutoff_factor = 1\n")
_scene("mesh-cutoff-1e12", _FEM_BASE + "\n[mesh]\ncutoff_factor = 1e12\n", fem=True,
       note="modes up to 1e12 x 15 kHz: the CLI refuses --cutoff-factor 1e12")
_scene("mesh-resolution-ultra", _FEM_BASE + '\n[mesh]\nresolution = "ultra"\n')
_scene("map-mesh-factor-half", _BASE + "\n[map]\nmesh_factor = 0.5\n")
_scene("map-one-diameter", _sub('compute = ["stiffness", "dispersion"]', 'compute = ["hypothesis"]')
       + _MAGNET + "\n[map]\ndiameters_mm = [10.0]\n")
_scene("table-diameters-only", _BASE + "\n[table]\ndiameters_mm = [10.0]\n")
_scene("table-forces-neg", _BASE + "\n[table]\nforces_N = [-5.0]\n")
_scene("table-n-frequencies-huge", _sub('compute = ["stiffness", "dispersion"]', 'compute = ["substrate-table"]')
       + "\n[table]\ndiameters_mm = [10.0]\nheights_mm = [4.0]\nn_frequencies = 100000000\n", fem=True,
       note="1e8 table frequencies: the CLI refuses --f-range-Hz 0 1000 1e8")
_scene("table-height-1e9", _sub('compute = ["stiffness", "dispersion"]', 'compute = ["substrate-table"]')
       + "\n[table]\ndiameters_mm = [10.0]\nheights_mm = [1e9]\n", fem=True, note="H/D = 1e8")
case("scene-dry-run-invalid", ["run", "{scene}", "--dry-run"], REFUSE, scene="[study\n")
case("scene-dry-run-nan", ["run", "{scene}", "--dry-run", "--json"], REFUSE, scene=_sub("F0_N = 4.0", "F0_N = nan"))

#: The fast subset (no finite elements, no large output) the unit tests run in-process.
QUICK = (
    "stiffness--F0-N=neg", "stiffness--F-N=nan", "stiffness--bead-diameter-mm=word", "stiffness--bead-nu=half",
    "stiffness-control", "stiffness-missing-value", "stiffness-shear-model-banana", "stiffness-KtS-and-eta2",
    "stiffness-no-command", "stiffness-out-file", "stiffness-out-under-file", "stiffness-out-empty",
    "stiffness-out-foreign", "stiffness-out-prev", "dispersion--nk=2", "dispersion--nk=10M",
    "dispersion-plane-diagonal", "fit-shear--gap-edge-Hz=zero", "fit-shear--gap-edge-Hz=unreachable",
    "fit-shear-KtS-given", "complex-bands--f-range-Hz=lo>hi", "complex-bands--f-range-Hz=n-nan",
    "complex-bands--f-range-Hz=hi-inf", "complex-bands--f-Hz=nan", "chain--beads=million", "chain--loss-factor=inf",
    "chain-control", "run-scene-missing", "run--workers=0", "run-out-file", "scene-invalid-toml-unclosed",
    "scene-key-without-unit", "scene-duplicate-magnet-names", "scene-drive-outside-planes", "scene-nk-huge",
    "scene-fem-item-without-magnets",
)
_missing = set(QUICK) - _NAMES
if _missing:
    raise RuntimeError(f"QUICK names unknown cases: {sorted(_missing)}")
CASES[:] = [replace(c, inproc=c.name in QUICK) for c in CASES]


# ============================================================================= running and classifying


def prepare(case: Case, cwd: Path) -> Path | None:
    """Make the case's files in ``cwd``; returns the scene path (if any)."""
    for item in case.prep:
        kind, name = item.split(":", 1)
        p = cwd / name
        if kind == "file":
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text("not a folder\n")
        elif kind == "foreign":
            p.mkdir(parents=True)
            (p / "thesis.tex").write_text("someone's work\n")
        elif kind == "empty":
            p.mkdir(parents=True)
        elif kind == "text":  # text:NAME:CONTENT
            name, content = name.split(":", 1)
            p = cwd / name
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(content + "\n")
        elif kind == "fifo":
            os.mkfifo(p)
        elif kind == "prev":
            p.mkdir(parents=True)
            (p / "old.csv").write_text("a\n1\n")
            (p / "provenance.json").write_text(json.dumps(
                {"femgran_version": "0", "command": "stiffness", "files": ["old.csv", "provenance.json"],
                 "sha256": {"old.csv": hashlib.sha256(b"a\n1\n").hexdigest()}}))
        else:
            raise ValueError(f"unknown prep {item!r}")
    if case.scene is None:
        return cwd / "scene.toml"
    path = cwd / "scene.toml"
    if isinstance(case.scene, bytes):
        path.write_bytes(case.scene)
    else:
        path.write_text(case.scene, encoding="utf-8")
    return path


def _scenes_dir() -> str:
    from femgran.study.scene import scenes_dir  # light: standard library + materials

    return str(scenes_dir())


def argv_of(case: Case, scene: Path | None) -> list:
    out = []
    for a in case.argv:
        a = a.replace("{scenes}", _scenes_dir()) if "{scenes}" in a else a
        a = a.replace("{scene}", str(scene)) if "{scene}" in a else a
        out.append(a)
    return out


def snapshot(root: Path) -> dict:
    """{relative path: (kind, size, mtime_ns)} of everything under ``root``."""
    snap = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for d in dirnames:
            p = Path(dirpath) / d
            snap[str(p.relative_to(root))] = ("dir", 0, 0)
        for f in filenames:
            p = Path(dirpath) / f
            try:
                st = p.lstat()
            except OSError:
                continue
            snap[str(p.relative_to(root))] = ("file", st.st_size, st.st_mtime_ns)
    return snap


def out_path_of(argv: list, cwd: Path) -> Path | None:
    """The output folder the invocation names (``run``'s default ``femgran-out`` included)."""
    for i, a in enumerate(argv):
        if a == "--out" and i + 1 < len(argv):
            return cwd / argv[i + 1] if argv[i + 1].strip() else None
        if a.startswith("--out="):
            return cwd / a.split("=", 1)[1]
    if argv and argv[0] == "run" and "--dry-run" not in argv:
        return cwd / "femgran-out"
    return None


def _reject_constant(c):
    raise ValueError(f"non-finite JSON constant {c}")


def _finite_float(s):
    v = float(s)
    if not math.isfinite(v):
        raise ValueError(f"non-finite JSON number {s}")
    return v


def json_problem(text: str) -> str | None:
    """None if ``text`` is one JSON object with only finite numbers, else what is wrong."""
    try:
        obj = json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float)
    except ValueError as exc:
        return f"JSON does not parse or has NaN/inf: {str(exc)[:120]}"
    if not isinstance(obj, dict):
        return f"JSON is a {type(obj).__name__}, not an object"
    return None


def _csv_nonfinite(path: Path) -> bool:
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return False
    for tok in text.replace("\n", ",").split(","):
        t = tok.strip().lower()
        if t in ("nan", "inf", "-inf", "+inf", "infinity", "-infinity"):
            return True
    return False


#: The files the earlier femgran output of a "prev:NAME" prep lists in its manifest (its only manifest).
PREV_MANIFEST_FILES = ("old.csv",)


def check_out_folder(out: Path, kept: dict | None = None) -> list:
    """Problems of a successful run's output folder.

    ``kept``: {path relative to ``out``: snapshot entry} of the files that were there before and are
    not femgran's: they must still be there, unchanged, and need not be in the manifest.
    """
    kept = kept or {}
    problems = []
    if not out.is_dir():
        return [f"exit 0 but no output folder {out.name}"]
    prov = out / "provenance.json"
    if not prov.is_file():
        problems.append("output folder has no provenance.json")
    else:
        try:
            rec = json.loads(prov.read_text(), parse_constant=_reject_constant, parse_float=_finite_float)
            files = set(rec.get("files", []))
            actual = {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()} - set(kept)
            gone = [k for k in kept if not (out / k).is_file() or (out / k).stat().st_size != kept[k][1]]
            if gone:
                problems.append(f"a file femgran did not write was removed or changed: {gone[0]}")
            if files != actual:
                problems.append(f"manifest != files (missing {sorted(files - actual)[:3]}, "
                                f"extra {sorted(actual - files)[:3]})")
        except ValueError as exc:
            problems.append(f"provenance.json: {str(exc)[:100]}")
    for p in out.rglob("*.json"):
        if p.name == "provenance.json":
            continue
        msg = json_problem(p.read_text(errors="replace"))
        if msg:
            problems.append(f"{p.name}: {msg}")
    bad_csv = [p.name for p in out.rglob("*.csv") if _csv_nonfinite(p)]
    if bad_csv:
        problems.append(f"NaN/inf in CSV output: {', '.join(sorted(bad_csv)[:4])}")
    return problems


def classify(case: Case, code, stdout: str, stderr: str, elapsed: float, cwd: Path, before: dict,
             after: dict, out: Path | None, cache_files: int, timed_out: bool = False,
             killed: bool = False) -> tuple:
    """(class, problems) of one finished case.

    ``timed_out``: stopped by SIGTERM after the timeout; ``killed``: SIGTERM did not stop
    it within :data:`TERM_GRACE_S` and it was SIGKILLed (its staging folder then stays
    until the next run, as documented, and is not counted).
    """
    problems = []
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    if timed_out:
        problems.append(f"timeout after {elapsed:.0f} s (bad input must be refused before work)")
    if killed:
        problems.append(f"did not stop within {TERM_GRACE_S:g} s of SIGTERM (SIGKILL needed)")
    if "Traceback (most recent call last)" in stderr or "Traceback (most recent call last)" in stdout:
        problems.append("traceback")
    stages = [k for k in after if ".stage-" in Path(k).name or ".old-" in Path(k).name]
    if stages and not killed:
        problems.append(f"staging folder left behind: {stages[0]}")
    changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
    if out is not None:
        try:
            rel_out = str(out.relative_to(cwd))
        except ValueError:
            rel_out = None
    else:
        rel_out = None

    def under_out(k):  # the output folder, what is in it, and the folders made to hold it
        if rel_out is None or rel_out in ("", "."):
            return False
        return k == rel_out or k.startswith(rel_out + os.sep) or rel_out.startswith(k + os.sep)

    if code in (1, 2):
        if len(lines) != 1:
            problems.append(f"{len(lines)} lines on stderr (want exactly 1)")
        if stdout.strip():
            problems.append("output on stdout with a non-zero exit")
        if changed and not stages:
            problems.append(f"files changed in the working folder: {changed[0]}")
        first = lines[0] if lines else ""
        if any(m.lower() in first.lower() for m in INTERNAL_MARKERS):
            problems.append("internal error surfaced as the message")
        if code == 2:
            if cache_files:
                problems.append(f"refused after work started ({cache_files} cache files written)")
            if elapsed > SLOW_REFUSAL_S:
                problems.append(f"refused only after {elapsed:.1f} s (work started)")
        else:
            names = [e for e in INTERNAL_EXCEPTIONS if f"failed: {e}:" in first or first.startswith(f"{e}:")]
            if names:
                problems.append(f"uncaught {names[0]} reported as a failed computation")
    elif code == 0:
        if "--json" in case.argv:
            msg = json_problem(stdout)
            if msg:
                problems.append(msg)
        other = [k for k in changed if not under_out(k)]
        if other:
            problems.append(f"files changed outside the output folder: {other[0]}")
        if out is not None:
            rel = str(out.relative_to(cwd)) if out.is_relative_to(cwd) else None
            kept = {}
            if rel is not None:  # the user's files that were in the folder (not a manifest's): kept
                for k, v in before.items():
                    if k.startswith(rel + "/") and v[0] == "file" and not k.endswith("provenance.json"):
                        inner = k[len(rel) + 1:]
                        if inner not in PREV_MANIFEST_FILES:
                            kept[inner] = v
            problems.extend(check_out_folder(out, kept))
    elif not timed_out:
        problems.append(f"exit code {code}")
    # the expectation
    if not timed_out:
        if case.expect == REFUSE and code != 2:
            problems.append(f"bad input not refused (exit {code}, want 2)")
        elif case.expect == RUN and code != 0:
            problems.append(f"valid input did not run (exit {code}, want 0)")
        elif case.expect == FAIL and code != 1:
            problems.append(f"want exit 1, got {code}")
        elif case.expect == NOT_RUN and code == 0:
            problems.append("impossible input accepted (exit 0, want 1 or 2)")
    if problems:
        return "VIOLATION", problems
    return {0: "OK-ran", 1: "OK-failed", 2: "OK-refused"}[code], []


def remarks(case: Case, code, stderr: str) -> list:
    """Soft findings: not breaches of the contract, worth a look."""
    notes = []
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    first = lines[0] if lines else ""
    if code == 2 and case.scene is not None and "--out" in case.argv and "scene.toml" not in first \
            and "--out" not in first:
        notes.append("scene refused without naming the file, line and key")
    if code == 0 and case.note and case.expect == ANY:
        notes.append(f"accepted: {case.note}")
    if code == 0 and any("Warning" in ln for ln in lines):
        notes.append("a Python warning on stderr: " + next(ln for ln in lines if "Warning" in ln)[:100])
    return notes


def run_case(case: Case, timeout: float = TIMEOUT_S, keep: bool = False) -> Outcome:
    """Run one case in a subprocess in a fresh temporary folder and classify it."""
    root = Path(tempfile.mkdtemp(prefix="femgran-hostile-"))
    cwd, cache = root / "cwd", root / "cache"
    cwd.mkdir()
    try:
        scene = prepare(case, cwd)
        argv = argv_of(case, scene)
        out = out_path_of(argv, cwd)
        before = snapshot(cwd)
        env = dict(os.environ, FEMGRAN_CACHE_DIR=str(cache), MPLBACKEND="Agg", PYTHONUNBUFFERED="1",
                   OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
        env.pop("PYTHONWARNINGS", None)
        so_path, se_path = root / "stdout", root / "stderr"
        timed_out = killed = False
        t = time.perf_counter()
        with open(so_path, "wb") as so, open(se_path, "wb") as se:
            proc = subprocess.Popen([sys.executable, "-m", "femgran", *argv], cwd=cwd, env=env, stdout=so, stderr=se,
                                    stdin=subprocess.DEVNULL, start_new_session=True)
            try:
                code = proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                # SIGTERM first (femgran unwinds it like Ctrl-C and removes its staging folder),
                # then SIGKILL to the case's own process group
                timed_out = True
                elapsed = time.perf_counter() - t
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(timeout=TERM_GRACE_S)
                except subprocess.TimeoutExpired:
                    killed = True
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                code = proc.wait()
        if not timed_out:
            elapsed = time.perf_counter() - t
        size = so_path.stat().st_size
        stdout = so_path.read_bytes()[:200_000_000].decode("utf-8", "replace") if size < 200_000_000 else \
            "<stdout larger than 200 MB>"
        stderr = se_path.read_bytes()[:1_000_000].decode("utf-8", "replace")
        after = snapshot(cwd)
        cache_files = sum(1 for p in cache.rglob("*") if p.is_file()) if cache.exists() else 0
        cls, problems = classify(case, None if timed_out else code, stdout, stderr, elapsed, cwd, before, after, out,
                                 cache_files, timed_out, killed)
        if size >= 200_000_000 and cls != "VIOLATION":
            cls, problems = "VIOLATION", [f"{size / 1e6:.0f} MB on stdout"]
        return Outcome(case, None if timed_out else code, elapsed, stdout[:2000], stderr[:20000], cls, problems,
                       remarks(case, None if timed_out else code, stderr))
    finally:
        if not keep:
            shutil.rmtree(root, ignore_errors=True)


def _short(text: str, n: int) -> str:
    text = text.replace("\n", " ")
    return text if len(text) <= n else text[: n - 1] + "…"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2, help="cases run in parallel (%(default)s)")
    ap.add_argument("--timeout", type=float, default=TIMEOUT_S, help="per-case timeout [s] (%(default)s)")
    ap.add_argument("-k", dest="select", default=None, help="only cases whose name contains this")
    ap.add_argument("--list", action="store_true", help="list the cases and stop")
    ap.add_argument("--json-report", default=None, help="also write every outcome to this JSON file")
    opts = ap.parse_args(argv)
    cases = [c for c in CASES if opts.select is None or opts.select in c.name]
    if opts.list:
        for c in cases:
            print(f"{c.name:<45} {c.expect:<8} {' '.join(c.argv)}")
        print(f"{len(cases)} cases ({sum(c.scene is not None for c in cases)} scene files)")
        return 0
    t0 = time.perf_counter()
    outcomes = []
    with cf.ThreadPoolExecutor(max_workers=max(1, opts.jobs)) as pool:
        futs = {pool.submit(run_case, c, opts.timeout): c for c in cases}
        for i, fut in enumerate(cf.as_completed(futs), 1):
            o = fut.result()
            outcomes.append(o)
            print(f"[{i:3d}/{len(cases)}] {o.cls:<10} {o.elapsed_s:6.1f}s {o.case.name}", file=sys.stderr, flush=True)
    wall = time.perf_counter() - t0
    order = {c.name: i for i, c in enumerate(cases)}
    outcomes.sort(key=lambda o: order[o.case.name])
    print(f"{'case':<45} {'exit':>4}  {'class':<10} {'time':>6}  first stderr line / problem")
    for o in outcomes:
        code = "T/O" if o.code is None else str(o.code)
        print(f"{o.case.name:<45} {code:>4}  {o.cls:<10} {o.elapsed_s:5.1f}s  {_short(o.first_err, 110)}")
        for p in o.problems:
            print(f"{'':<45} {'':>4}  {'':<10} {'':>6}  !! {p}")
        for n in o.notes:
            print(f"{'':<45} {'':>4}  {'':<10} {'':>6}  ~~ note: {n}")
    viol = [o for o in outcomes if o.violation]
    by_class = {}
    for o in outcomes:
        by_class[o.cls] = by_class.get(o.cls, 0) + 1
    print()
    print(f"{len(outcomes)} cases in {wall:.0f} s: " + ", ".join(f"{k} {v}" for k, v in sorted(by_class.items())))
    if opts.json_report:
        Path(opts.json_report).write_text(json.dumps([
            {"case": o.case.name, "argv": list(o.case.argv), "expect": o.case.expect, "code": o.code,
             "elapsed_s": round(o.elapsed_s, 2), "class": o.cls, "problems": o.problems, "notes": o.notes, "stderr": o.stderr[-4000:],
             "stdout_head": o.stdout[:300], "note": o.case.note} for o in outcomes], indent=1))
    print(f"{len(outcomes) - len(viol)} passed, {len(viol)} failed")
    return 1 if viol else 0


if __name__ == "__main__":
    sys.exit(main())
