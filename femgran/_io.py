"""Output helpers: atomic file writes and provenance records."""

from __future__ import annotations

import csv
import io
import json
import os
import platform
import sys
import tempfile
import shutil
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import scipy

from ._version import __version__

__all__ = ["atomic_write_bytes", "atomic_write_text", "write_json", "write_csv", "provenance", "staged_output"]


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    A reader (or a crash) never sees a half-written file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path, text: str) -> Path:
    """Text version of :func:`atomic_write_bytes` (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def to_json(obj, indent: int | None = None) -> str:
    """JSON text of ``obj`` (numpy arrays and scalars allowed)."""
    return json.dumps(obj, indent=indent, default=_json_default, allow_nan=False)


def write_json(path, obj) -> Path:
    """Atomically write ``obj`` as indented JSON."""
    return atomic_write_text(path, to_json(obj, indent=2) + "\n")


def write_csv(path, header: list[str], rows) -> Path:
    """Atomically write a CSV table (``rows``: an iterable of sequences)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([f"{x:.10g}" if isinstance(x, float) else x for x in r])
    return atomic_write_text(path, buf.getvalue())


def provenance(command: str, inputs: dict, timings_s: dict | None = None, **extra) -> dict:
    """A provenance record: package and library versions, inputs, timings, time stamp."""
    rec = {
        "femgran_version": __version__,
        "command": command,
        "argv": sys.argv,
        "inputs": inputs,
        "timings_s": timings_s or {},
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "platform": platform.platform(),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    rec.update(extra)
    return rec


def _remove_stale_stages(out: Path) -> None:
    """Delete staging folders of ``out`` whose process no longer runs."""
    for d in out.parent.glob(f".{out.name}.stage-*"):
        try:
            pid = int(d.name[len(f".{out.name}.stage-"):].split("-", 1)[0])
        except ValueError:
            continue
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
        except (PermissionError, OSError):
            pass  # alive (another user's) or unknowable: leave it


@contextmanager
def staged_output(out: str | os.PathLike):
    """Yield a staging folder; on success move its files into ``out``, on error delete it.

    A command that fails half-way (bad input found late, a solver error, Ctrl-C,
    SIGTERM) leaves ``out`` as it was: no half-written set of outputs. The staging
    folder's name carries the process id; one left by a killed process (SIGKILL) is
    removed by the next run.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_stages(out)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.stage-{os.getpid()}-", dir=out.parent))
    try:
        yield stage
        out.mkdir(parents=True, exist_ok=True)
        for f in sorted(stage.rglob("*")):
            if f.is_file():
                dest = out / f.relative_to(stage)
                dest.parent.mkdir(parents=True, exist_ok=True)
                os.replace(f, dest)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
