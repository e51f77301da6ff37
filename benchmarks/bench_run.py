"""Wall time of `femgran run` (the paper's study) cold and warm, as a user runs it.

Cold: an empty result and mesh cache (a fresh FEMGRAN_CACHE_DIR); warm: the same cache
again. Each run is a separate `python -m femgran run` process, so imports count.
Targets on a 2-core machine (issue 21, the joint test over its (D, H) grid): cold <= 300 s,
warm <= 5 s (issue 22: warm <= 3 s, cold <= 90 s). Prints the study's own timings (provenance.json) of
each run, and the load average
(the figures are only as good as the machine was quiet).

    python benchmarks/bench_run.py [SCENE]                 # cold, then warm twice
    python benchmarks/bench_run.py [SCENE] --warm CACHE    # warm only, on a filled cache (3 runs)
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COLD_TARGET_S, WARM_TARGET_S = 300.0, 5.0


def timed_run(scene, out, env):
    cmd = [sys.executable, "-m", "femgran", "run", *([scene] if scene else []), "--out", str(out)]
    t = time.perf_counter()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise SystemExit(f"femgran run failed:\n{r.stderr}")
    prov = json.loads((Path(out) / "provenance.json").read_text())
    return wall, r.stdout.strip().splitlines()[-1], prov["timings_s"]


def _parts(timings) -> str:
    return ", ".join(f"{k} {v:.2f}" for k, v in timings.items() if v >= 0.05)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default=None)
    ap.add_argument("--warm", metavar="CACHE", help="a filled cache folder: time warm runs only")
    args = ap.parse_args()
    print(f"femgran run {args.scene or '(paper study)'} on {os.cpu_count()} cores, load {os.getloadavg()}")
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(args.warm) if args.warm else Path(tmp) / "cache"
        env = dict(os.environ, FEMGRAN_CACHE_DIR=str(cache))
        if not args.warm:
            cold, last, parts = timed_run(args.scene, Path(tmp) / "cold", env)
            n = len(list((cache / "results" / "magnet-solution").glob("*.npz")))
            print(f"  cold (empty cache, {n} FEM solves): {cold:6.1f} s   target <= {COLD_TARGET_S:g} s: "
                  f"{'met' if cold <= COLD_TARGET_S else 'NOT met'}")
            print(f"  last line printed: {last}")
            print(f"  cold run's parts (s): {_parts(parts)}")
        warm = []
        for i in range(2 if not args.warm else 3):
            w, _, parts = timed_run(args.scene, Path(tmp) / f"warm{i}", env)
            warm.append(w)
            print(f"  warm run {i + 1}: {w:6.1f} s; parts (s): {_parts(parts)}")
        print(f"  warm (all reused): best {min(warm):.1f} s   target <= {WARM_TARGET_S:g} s: "
              f"{'met' if min(warm) <= WARM_TARGET_S else 'NOT met'}")
    print(f"  load at the end {os.getloadavg()}")


if __name__ == "__main__":
    main()
