"""Speed of the substrate-stiffness path.

1. C(omega) at 1000 frequencies after one eigen solve (default tall magnet), and
   its largest difference from direct harmonic solves at a few of them.
2. A table of 10 geometries x 5 forces x 301 frequencies x 2 shear models, with
   1 and 2 local worker processes.

    python benchmarks/bench_substrate.py
"""

import time

import numpy as np

from femgran.lattice.contact import paper_setup
from femgran.fem.compliance import harmonic_compliance, interface_compliance
from femgran.fem.magnet import tall_magnet, build_magnet
from femgran.fem.modes import solve_modes
from femgran.coupling.tables import SweepSpec, substrate_table
from femgran.materials import NDFEB


def main():
    model, _ = build_magnet(tall_magnet())
    t = time.perf_counter()
    modes = solve_modes(model, 20, classify=False)
    ic = interface_compliance(model, modes)
    t_setup = time.perf_counter() - t
    f = np.linspace(0, 15000, 1000)
    t = time.perf_counter()
    C = ic.dynamic(f)
    t_eval = time.perf_counter() - t
    check = np.array([100.0, 3000.0, 9000.0])
    Ch = harmonic_compliance(model, check)
    err = max(np.abs(ic.dynamic(check)[i] - Ch[i]).max() / np.abs(Ch[i]).max() for i in range(3))
    print(f"tall magnet, {model.ndof} DOF, 20 modes: eigen solve + static compliance {t_setup:.2f} s")
    print(f"C(omega) at 1000 frequencies: {t_eval * 1e3:.2f} ms; max rel. difference to direct solves "
          f"at 100/3000/9000 Hz: {err:.1e}")

    sweep = SweepSpec(diameters=(8e-3, 10e-3), heights=(4e-3, 10e-3, 20e-3, 30e-3, 42.94e-3),
                      forces=(2.0, 5.0, 10.0, 15.0, 20.0), shear_models=("hertz", "rough"),
                      frequencies=tuple(np.linspace(0, 15000, 301)), setup=paper_setup(), magnet=NDFEB)
    for workers in (1, 2):
        t = time.perf_counter()
        rows, geoms = substrate_table(sweep, workers=workers, progress=False)
        wall = time.perf_counter() - t
        print(f"table 10 geometries x 5 forces x 301 frequencies x 2 models = {len(rows)} rows, "
              f"{workers} worker(s): {wall:.1f} s (per geometry: "
              f"{np.mean([g.wall_s for g in geoms]):.1f} s mean, modes up to 2.5 x 15 kHz)")


if __name__ == "__main__":
    main()
