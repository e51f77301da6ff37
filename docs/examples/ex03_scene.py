"""
A scene from Python: parse it, plan it, run it, read the results
================================================================

A scene (TOML, ``docs/user-guide.md``) says what to compute; :func:`femgran.study.plan_scene`
plans the minimal work and :func:`femgran.study.run_study` runs it, as ``femgran run SCENE``
does. This one is a rigid-substrate scene in the horizontal plane only: no finite elements are
involved, so it runs in a second.

Run: ``python docs/examples/ex03_scene.py``
"""

from femgran.study.scene import parse_scene
from femgran.study import plan_scene, run_study

SCENE = """
[study]
name = "horizontal"
compute = ["dispersion", "complex-bands"]
planes = ["horizontal"]
f_range_Hz = [100.0, 12000.0]

[beads]
diameter_mm = 15.875

[contacts]
F0_N = 4.0
F_N = 10.0
shear_model = "value"
Kt_S_N_per_m = 2.36e6
"""


def main():
    scene = parse_scene(SCENE)
    plan = plan_scene(scene)
    print(plan.describe())
    result = run_study(plan, progress=False)
    gaps = result.dispersion.gaps["horizontal"]
    print("horizontal gaps (Hz):", ", ".join(f"[{lo:.0f}, {hi:.0f}]" for lo, hi in gaps))
    cb = result.complex_bands["rigid"]
    # inside the second gap every root is evanescent: the least attenuation per cell
    lo, hi = gaps[-1]
    i = abs(cb.f_Hz - 0.5 * (lo + hi)).argmin()
    print(f"at {cb.f_Hz[i]:.0f} Hz: least attenuation {min(abs(cb.k[i].imag)) * cb.lattice_constant:.3f} Np/cell, "
          f"{len(cb.k[i])} roots")


if __name__ == "__main__":
    main()
