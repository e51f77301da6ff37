"""``femgran run``: a study (scene TOML; default the paper's), planned, computed and reported."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from .._cache import ResultCache
from .._parallel import check_scheduler
from ..report import FigureRenderer, write_report
from ..study import default_scene_path, load_scene, plan_scene, run_study
from ..study.plan import check_plan_budget
from . import json_output
from ._options import output_folder

__all__ = ["register"]


def register(sub) -> None:
    """Add ``run`` to the ``femgran`` subparsers."""
    p = sub.add_parser("run", help="run a study (scene TOML; default: the paper's) and write its report")
    p.add_argument("scene", nargs="?", type=Path, default=None,
                   help="scene file (default: the paper's study, scenes/paper.toml)")
    p.add_argument("--json", action="store_true", help="print the hypothesis numbers as one JSON object")
    p.add_argument("--out", metavar="DIR", type=output_folder, default=Path("femgran-out"),
                   help="output folder (%(default)s)")
    p.add_argument("--data-dir", metavar="DIR", type=Path, action="append", default=[],
                   help="a folder the scene's data files (a measured spectrum) may come from, besides the "
                        "scene's own folder (repeatable; default: only the scene's folder)")
    p.add_argument("--dry-run", action="store_true", help="print the plan (what is reused, what computed) and stop")
    p.add_argument("--no-cache", action="store_true", help="neither read nor write the result cache")
    p.add_argument("--workers", type=int, default=None, help="local processes for the FEM solves (default: CPU count)")
    p.add_argument("--force", action="store_true",
                   help="run even when the size guard estimates more memory or time than this machine has, "
                        "and write into an --out folder that holds files femgran did not write (kept)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="a Dask distributed scheduler (tcp://host:8786) to run the FEM solves and the joint test's "
                        "array forces on instead of local processes (needs femgran[dask]; the workers must see "
                        "this machine's cache folder; default: local processes)")
    p.add_argument("--scheduler-timeout-s", type=float, default=10.0,
                   help="how long to wait for the scheduler [s] (%(default)s)")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=cmd_run)


def cmd_run(args) -> dict:
    """The study of a scene: plan, compute what the cache lacks, report."""
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if not (math.isfinite(args.scheduler_timeout_s) and args.scheduler_timeout_s > 0):
        raise ValueError(f"--scheduler-timeout-s must be finite and > 0, got {args.scheduler_timeout_s}")
    t0 = time.perf_counter()
    scene = load_scene(args.scene if args.scene is not None else default_scene_path(), data_dirs=args.data_dir)
    if args.dry_run:
        plan = plan_scene(scene, ResultCache(enabled=not args.no_cache))
        if not args.json:
            print(plan.describe())
        out = json_output.dry_run(plan)
        if args.json:
            json_output.check_keys("run --dry-run", out)
        return out
    # the figure helper process starts with the first figure the cache lacks (a warm run draws none)
    if args.scheduler is not None:  # an unreachable cluster is said before any work
        check_scheduler(args.scheduler, args.scheduler_timeout_s)
    with FigureRenderer(workers=min(2, args.workers or 2)) as renderer:
        cache = ResultCache(enabled=not args.no_cache)
        renderer.cache = cache  # a figure drawn before from the same inputs is copied, not drawn
        plan = plan_scene(scene, cache)
        check_plan_budget(plan, workers=args.workers, force=args.force)
        progress = not args.json
        if progress:
            print(plan.describe(), file=sys.stderr, flush=True)
        result = run_study(plan, cache=cache, workers=args.workers, progress=progress, scheduler=args.scheduler,
                           scheduler_timeout_s=args.scheduler_timeout_s)
        if progress:
            print("femgran: writing the report", file=sys.stderr, flush=True)
        out = json_output.run(result)
        write_report(result, args.out, total_s=time.perf_counter() - t0, renderer=renderer, run_json=out,
                     plan_json=json_output.dry_run(plan))
    if args.json:
        json_output.check_keys("run", out)
    if not args.json:
        for m in out["magnets"]:
            print(m["verdict"])
        args.epilogue = f"report: {args.final_out / 'report.md'}"
    return out
