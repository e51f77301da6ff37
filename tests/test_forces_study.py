"""The magnets' own pull on their beads in the study (``[[magnets]] F_N = "magnetic"``)."""

import numpy as np
import pytest

from femgran._cache import ResultCache
from femgran.lattice import hertz_sphere_on_flat
from femgran.study import plan_scene, run_study
from femgran.study.forces import PaperMagnet, _contour_height, force_of, paper_magnet
from femgran.study.hypothesis import HypothesisMap
from femgran.study.scene import parse_scene

SCENE = """\
[study]
name = "forces"
compute = ["magnet-modes"]
planes = ["sagittal"]
f_range_Hz = [100.0, 5000.0]

[beads]
diameter_mm = 15.875

[contacts]
F0_N = 4.0
F_N = 10.0

[[magnets]]
name = "short"
diameter_mm = 10.0
height_mm = 4.0
F_N = "magnetic"

[[magnets]]
name = "fixed"
diameter_mm = 10.0
height_mm = 4.0
F_N = 12.5
"""


def test_contour_height_inverts_a_power_law():
    H = np.array([10.0, 20.0, 40.0, 80.0])
    f = 1e6 / H**2  # f ~ H^-2: log-log interpolation is exact
    assert _contour_height(H, f, 1e6 / 30.0**2) == pytest.approx(30.0, rel=1e-12)
    assert _contour_height(H, f, 1.0) is None  # outside the column


def test_paper_magnet_finds_the_diameter_of_the_target_force(monkeypatch):
    """A synthetic map (f1 = c D / H^2) and force (F = k D^2 H^0): the D with F = target is found exactly."""
    import femgran.study.forces as forces

    D = np.array([6.0, 8.0, 10.0, 12.0])
    H = np.array([10.0, 20.0, 40.0, 80.0])
    f1 = 3.4e3 * (40.0**2 / 10.0) * D[:, None] / H[None, :] ** 2
    hmap = HypothesisMap(D, H, f1, np.zeros_like(f1), {}, 3400.0)

    class F:
        def __init__(self, v):
            self.F_N = v

    monkeypatch.setattr(forces, "magnet_force", lambda d, h, *a, **k: F(0.25 * d**2))
    scene = parse_scene(SCENE)
    pm = paper_magnet(hmap, scene, None, f_target_Hz=3400.0, F_target_N=16.0)  # 0.25 D^2 = 16 at D = 8
    assert isinstance(pm, PaperMagnet) and pm.D_at_target_mm == pytest.approx(8.0)
    assert pm.H_at_target_mm == pytest.approx(np.sqrt(40.0**2 * 8.0 / 10.0), rel=1e-3)
    none = paper_magnet(hmap, scene, None, f_target_Hz=3400.0, F_target_N=100.0)
    assert none.D_at_target_mm is None and none.F_N.max() == pytest.approx(36.0)


@pytest.mark.gmsh
def test_magnetic_force_sets_the_contact(tmp_path):
    scene = parse_scene(SCENE)
    cache = ResultCache(tmp_path)
    res = run_study(plan_scene(scene, cache), cache=cache, workers=1, progress=False)
    short, fixed = res.magnets
    assert short.force is not None and fixed.force is None
    assert 10.0 < short.F_N < 13.5 and short.F_N == short.force.F_N  # ~11.6 N (bench_force.py)
    assert fixed.F_N == 12.5 and force_of(scene, scene.magnets[1], None) == 12.5
    for mr in (short, fixed):
        c = hertz_sphere_on_flat(mr.F_N, 0.5 * 15.875e-3, scene.beads.material, mr.entry.material)
        assert mr.setup.Kt_N == pytest.approx(c.normal, rel=1e-12)
        assert mr.setup.Kt_S == pytest.approx(c.shear, rel=1e-12)
    # the force is cached: a second run reads it
    again = run_study(plan_scene(scene, cache), cache=cache, workers=1, progress=False)
    assert again.magnets[0].F_N == short.F_N
