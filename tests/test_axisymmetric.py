"""The axisymmetric (circumferential-harmonic) modes of a magnet against independent truth.

References: NGSolve's p-converged f1 of the three clamped magnets of benchmarks/bench_vs_ngsolve.py
(orders 4-7 on an hp-graded mesh, its own error <= 2.8e-6; docs/validation.md), the exact torsional
frequencies of a clamped-free circular cylinder, Rayleigh-Ritz monotonicity in p (nested spaces),
and femgran's own 3D P2 model within its estimated error.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from femgran.cli import json_output, main
from femgran.fem.axisymmetric import (
    DEFAULT_SECTION_ORDER, axisymmetric_modes, flexural_error_estimate, harmonic_frequencies, section_mesh,
)
from femgran.fem.magnet import EPOXY, MagnetSpec, magnet_modes
from femgran.materials import NDFEB

#: NGSolve p7 (bench_vs_ngsolve.py, 2026-12-18): f1 [Hz] of the clamped D 10 mm magnets, by height [m].
NGSOLVE_P7_F1_HZ = {42e-3: 3549.557615, 4e-3: 155865.3403, 1e-3: 692654.6537}


@pytest.mark.parametrize("height", sorted(NGSOLVE_P7_F1_HZ))
def test_f1_matches_ngsolve_reference_and_estimate_is_honest(height):
    spec = MagnetSpec(diameter=10e-3, height=height)
    modes = axisymmetric_modes(spec, 10)
    f1 = modes.first_flexural_Hz()
    err = f1 / NGSOLVE_P7_F1_HZ[height] - 1
    # measured 4.3e-6 / 1.9e-5 / 1.2e-5; femgran's 3D default is 1.4e-4 / 6.0e-4 / 7.8e-4 off
    assert 0 < err < 3e-5  # Rayleigh-Ritz: from above (the reference's own error is <= 2.8e-6)
    est = flexural_error_estimate(spec, modes)
    assert 0.5 <= est / err <= 2.0  # measured 0.99 / 0.90 / 0.95


def test_torsional_frequencies_are_the_exact_ones():
    # u_theta = r sin((2k-1) pi z / 2H) is an exact mode of a clamped-free circular cylinder: f = (2k-1) c_s / 4H
    H = 20e-3
    spec = MagnetSpec(diameter=10e-3, height=H)
    c_s = NDFEB.shear_wave_speed
    exact = [(2 * k - 1) * c_s / (4 * H) for k in (1, 2, 3)]
    for order, rtol in ((None, 1e-4), (6, 1e-7)):
        f = harmonic_frequencies(spec, 0, 6, order=order)
        torsional = sorted(x for x in f if min(abs(x / e - 1) for e in exact) < 1e-3)
        assert len(torsional) == 3
        # default order 4: the third (5 quarter-waves on 3 quads) 3.4e-5 off; order 6: all below 1e-7
        np.testing.assert_allclose(torsional, exact, rtol=rtol)
        assert abs(torsional[0] / exact[0] - 1) < 1e-7


def test_frequencies_fall_monotonically_with_order():
    # Q_p is contained in Q_{p+1} on the same grid: each eigenvalue decreases (or stays) as p rises
    spec = MagnetSpec(diameter=10e-3, height=8e-3)
    f = np.array([harmonic_frequencies(spec, n, 3, order=p) for p in (2, 3, 4, 5) for n in (0, 1)])
    f = f.reshape(4, 2, 3)
    assert np.all(np.diff(f, axis=0) <= 1e-9 * f[1:])
    assert np.all(np.diff(f, axis=0)[0] < 0)  # and strictly at the start


def test_agrees_with_the_3d_model_within_its_error():
    spec = MagnetSpec(diameter=10e-3, height=15e-3)
    ax = axisymmetric_modes(spec, 10)
    _, modes3d, _ = magnet_modes(spec, 10)
    # the 3D P2 default is within about 1e-3 of converged on the lowest modes (docs/validation.md, mesh
    # rule) and less close higher up (measured 4.5e-4 ... 2.9e-3 on these ten)
    np.testing.assert_allclose(modes3d.frequencies[:4], ax.frequencies[:4], rtol=1e-3)
    np.testing.assert_allclose(modes3d.frequencies, ax.frequencies, rtol=5e-3)
    assert np.all(modes3d.frequencies >= ax.frequencies * (1 - 1e-6))  # both from above; the 3D one higher
    assert modes3d.kinds == ax.kinds
    flex = [i for i, k in enumerate(ax.kinds) if k == "flexural"]
    assert sorted(ax.polarisation[i] for i in flex[:2]) == ["x", "z"]
    assert all(ax.harmonics[i] == 1 for i in flex)


def test_glue_layer_converges_and_matches_3d():
    spec = MagnetSpec(diameter=10e-3, height=42.94e-3, support="glue", glue=EPOXY, glue_thickness=100e-6)
    f = [harmonic_frequencies(spec, 1, 1, order=p)[0] for p in (3, 4, 5, 6, 7)]
    d = -np.diff(f)
    assert np.all(d > 0) and d[-1] < 0.3 * d[0]  # falling, and converging
    modes = axisymmetric_modes(spec, 2)
    assert modes.order == DEFAULT_SECTION_ORDER and modes.first_flexural_Hz() == pytest.approx(f[1], rel=1e-8)
    est = flexural_error_estimate(spec, modes)
    # against p = 7 less its last step (a limit below the true one: d falls by 0.2-0.4 per order here)
    err = f[1] / (f[-1] - d[-1]) - 1
    assert 0.5 <= est / err <= 2.0  # measured 0.89 (0.83 against 5 corner levels at p = 8, validation.md)
    # femgran's 3D default: 2955.48 Hz with its own estimate 3.4e-4 (docs/validation.md, every --top and --support)
    assert f[-1] == pytest.approx(2955.48, rel=1e-3)


def test_section_mesh_grades_toward_the_singular_corners():
    m = section_mesh(10e-3, 4e-3, 100e-6)
    assert m.r[0] == 0 and m.r[-1] == pytest.approx(5e-3) and m.z[0] == pytest.approx(-100e-6)
    assert 0.0 in m.z and m.glue_below == 0.0
    dr = np.diff(m.r)
    assert dr[-1] < 0.01 * dr[0]  # geometric toward the clamped edge r = R
    i0 = int(np.flatnonzero(m.z == 0.0)[0])
    assert np.diff(m.z)[i0] < 0.01 * np.diff(m.z).max()  # and toward the glue's top edge


@pytest.mark.parametrize("bad, match", [
    (dict(top="bead-mass"), "free top"),
    (dict(order=0), "order"),
    (dict(size=-1.0), "size"),
    (dict(n_modes=0), "number of modes"),
])
def test_bad_input_names_the_problem(bad, match):
    bad = dict(bad)  # the parameter is shared between runs
    spec_fields = {"top": bad.pop("top")} if "top" in bad else {}
    spec = MagnetSpec(diameter=10e-3, height=10e-3, **spec_fields)
    with pytest.raises(ValueError, match=match):
        axisymmetric_modes(spec, **({"n_modes": 4} | bad))


def test_cli_json_keys_and_out(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["modes", "--method", "axisymmetric", "--height-mm", "12", "--n", "6", "--json",
                 "--out", str(out)]) == 0
    r = json.loads(capsys.readouterr().out)
    json_output.check("modes", r)  # the schema's keys and types
    for key in ("modes", "ndof", "mesh", "timings_s", "backend", "orthogonality_error", "f_flex1_Hz",
                "f_flex1_error_estimate_rel", "top", "paper_f_flex1_Hz", "method", "section_order"):
        assert key in r
    assert len(r["modes"]) == 6 and {"f_Hz", "kind", "polarisation", "residual", "harmonic"} <= set(r["modes"][0])
    assert r["orthogonality_error"] < 1e-8 and max(m["residual"] for m in r["modes"]) < 1e-12
    assert (out / "modes.csv").read_text().count("\n") == 7 and (out / "provenance.json").exists()
    assert math.isfinite(r["f_flex1_error_estimate_rel"])


@pytest.mark.parametrize("argv, match", [
    (["--section-order", "4"], "--method axisymmetric"),
    (["--method", "axisymmetric", "--top", "bead-bonded"], "free top"),
    (["--method", "axisymmetric", "--section-order", "0"], "section-order"),
    (["--method", "axisymmetric", "--section-order", "11"], "[1, 10]"),  # refused before any work
    (["--method", "axisymmetric", "--nu", "0.49999999"], "within 5e-08 of 0.5"),  # round-off: +2.5e-3 there
    (["--method", "axisymmetric", "--section-order", "1", "--n", "60"], "more than half"),
])
def test_cli_refuses_what_the_method_does_not_do(argv, match, capsys):
    assert main(["modes", "--height-mm", "12", *argv]) != 0
    assert match in capsys.readouterr().err


def test_cli_estimates_at_every_order_and_guards_the_section_not_a_3d_mesh(capsys):
    # order 1 (no lower order: rho taken as 1/2) still reports an estimate, of its 11 % error's size
    assert main(["modes", "--method", "axisymmetric", "--height-mm", "12", "--section-order", "1", "--n", "2",
                 "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    f_ref = harmonic_frequencies(MagnetSpec(diameter=10e-3, height=12e-3), 1, 1, order=6)[0]
    assert r["f_flex1_error_estimate_rel"] >= 0.5 * (r["f_flex1_Hz"] / f_ref - 1) > 0
    # the 3D estimate of a 0.8 mm mesh (~4e5 P2 DOF) is not what a 2D section of ~1e4 DOF costs
    assert main(["modes", "--method", "axisymmetric", "--height-mm", "12", "--mesh-size-mm", "0.8", "--n", "2",
                 "--no-error-estimate", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ndof"] < 5e4


def test_poisson_ratio_near_one_half_stays_accurate_or_is_refused():
    # 1 - 2 nu = 2e-7, the nearest solved: f1 within its estimate of the p = 8 value
    spec = MagnetSpec(diameter=10e-3, height=20e-3, material=NDFEB.replace(nu=0.4999999))
    m = axisymmetric_modes(spec, 2)
    f8 = harmonic_frequencies(spec, 1, 1, order=8)[0]
    est = flexural_error_estimate(spec, m)
    assert 0 < m.first_flexural_Hz() / f8 - 1 <= 2 * est < 1e-3
    with pytest.raises(ValueError, match="within 5e-08 of 0.5"):
        axisymmetric_modes(MagnetSpec(diameter=10e-3, height=20e-3, material=NDFEB.replace(nu=0.49999999)), 2)


def test_lowest_modes_match_a_solve_of_every_harmonic_and_the_3d_model():
    # the 4 mm magnet's ten lowest hold harmonics 0, 1 and 2: against every harmonic up to 8 asked for ten pairs
    # (no probe, no stopping rule) and against the 3D model, whose P2 default is within ~1e-3 on the low modes
    spec = MagnetSpec(diameter=10e-3, height=4e-3)
    ax = axisymmetric_modes(spec, 10)
    assert 2 in ax.harmonics
    brute = sorted(f for n in range(9) for f in harmonic_frequencies(spec, n, 10) for _ in range(1 if n == 0 else 2))
    np.testing.assert_allclose(ax.frequencies, brute[:10], rtol=1e-9)
    _, modes3d, _ = magnet_modes(spec, 10)
    np.testing.assert_allclose(modes3d.frequencies, ax.frequencies, rtol=3e-3)
    assert np.all(modes3d.frequencies >= ax.frequencies * (1 - 1e-6))


def test_calibrate_with_the_section_finds_the_tall_preset_height(capsys):
    # the tall preset's 42.94 mm is the 3D default's calibration to 3.4 kHz, whose f1 is ~1e-4 high (H ~ f^-1/2)
    assert main(["calibrate", "--method", "axisymmetric", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["method"] == "axisymmetric" and r["f_Hz"] == pytest.approx(3400.0, rel=2e-5)
    assert r["height_mm"] == pytest.approx(42.94, rel=2e-4)
    f = axisymmetric_modes(MagnetSpec(diameter=10e-3, height=r["height_mm"] * 1e-3), 2).first_flexural_Hz()
    assert f == pytest.approx(3400.0, rel=2e-5)
    assert main(["calibrate", "--method", "axisymmetric", "--top", "bead-mass"]) == 2
    assert "free top" in capsys.readouterr().err
