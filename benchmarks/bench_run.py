"""Wall time of `femgran run` (the paper's study) cold and warm, as a user runs it.

Cold: an empty result and mesh cache (a fresh FEMGRAN_CACHE_DIR); warm: the same cache
again. Each run is a separate `python -m femgran run` process, so imports count.
Targets on a 2-core machine (issue 14, the whole hypothesis test with its D sweep): cold <= 120 s,
warm <= 5 s. Prints the study's own timings (provenance.json) of the warm run too.

    python benchmarks/bench_run.py [SCENE]
"""

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed_run(scene, out, env):
    cmd = [sys.executable, "-m", "femgran", "run", *([scene] if scene else []), "--out", str(out)]
    t = time.perf_counter()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise SystemExit(f"femgran run failed:\n{r.stderr}")
    return wall, r.stdout.strip().splitlines()[-1]


def main():
    scene = sys.argv[1] if len(sys.argv) > 1 else None
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, FEMGRAN_CACHE_DIR=str(Path(tmp) / "cache"))
        cold, last = timed_run(scene, Path(tmp) / "cold", env)
        warm, _ = timed_run(scene, Path(tmp) / "warm", env)
        warm2, _ = timed_run(scene, Path(tmp) / "warm2", env)
        n = len(list((Path(tmp) / "cache" / "results" / "magnet-solution").glob("*.npz")))
        prov = json.loads((Path(tmp) / "warm" / "provenance.json").read_text())
    print(f"femgran run {scene or '(paper study)'} on {os.cpu_count()} cores")
    print(f"  cold (empty cache, {n} FEM solves): {cold:6.1f} s   target <= 120 s: {'met' if cold <= 120 else 'NOT met'}")
    print(f"  warm (all reused):               {warm:6.1f} s, again {warm2:.1f} s   target <= 5 s: "
          f"{'met' if min(warm, warm2) <= 5 else 'NOT met'}")
    print(f"  last line printed: {last}")
    print("  warm run's parts (s): " + ", ".join(f"{k} {v:.2f}" for k, v in prov["timings_s"].items()))


if __name__ == "__main__":
    main()
