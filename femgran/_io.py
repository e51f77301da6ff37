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

__all__ = ["atomic_write_bytes", "atomic_write_text", "write_json", "write_csv", "provenance", "staged_output",
           "check_output_folder", "is_femgran_output", "check_user_file", "read_user_bytes", "read_user_text",
           "USER_TEXT_MAX_BYTES"]

#: Largest text file (scene, spectrum CSV) femgran reads from a user: 64 MiB is ~2 million CSV rows,
#: twenty times what a scene may use, and bounded where /dev/zero is not.
USER_TEXT_MAX_BYTES = 64 * 2**20


def check_user_file(path: str | os.PathLike, what: str, max_bytes: int) -> Path:
    """``path`` if it is a regular file of at most ``max_bytes``; else a ValueError naming it.

    Checked with ``stat`` before anything opens the file, so a FIFO (which would block the
    open), a device (``/dev/zero``, unbounded) or a folder is refused without reading.
    """
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise ValueError(f"{what} {_shown(path)}: no such file") from None
    except OSError as exc:
        raise ValueError(f"{what} {_shown(path)}: cannot read it ({exc.strerror or type(exc).__name__})") from None
    import stat as _stat
    if not _stat.S_ISREG(st.st_mode):
        kind = ("a folder" if _stat.S_ISDIR(st.st_mode) else "a FIFO" if _stat.S_ISFIFO(st.st_mode)
                else "a device" if _stat.S_ISCHR(st.st_mode) or _stat.S_ISBLK(st.st_mode)
                else "a socket" if _stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise ValueError(f"{what} {_shown(path)} is {kind}: give a regular file")
    if st.st_size > max_bytes:
        raise ValueError(f"{what} {_shown(path)} is {st.st_size / 2**20:.1f} MiB: at most "
                         f"{max_bytes / 2**20:g} MiB are read")
    return path


def read_user_bytes(path: str | os.PathLike, what: str, max_bytes: int = USER_TEXT_MAX_BYTES) -> bytes:
    """The bytes of a user's regular file of at most ``max_bytes`` (see :func:`check_user_file`).

    The read itself is bounded too: a file that grows after the check is cut off and refused.
    """
    path = check_user_file(path, what, max_bytes)
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise ValueError(f"{what} {_shown(path)}: cannot read it ({exc.strerror or type(exc).__name__})") from None
    if len(data) > max_bytes:
        raise ValueError(f"{what} {_shown(path)}: more than {max_bytes / 2**20:g} MiB")
    return data


def read_user_text(path: str | os.PathLike, what: str, max_bytes: int = USER_TEXT_MAX_BYTES) -> str:
    """:func:`read_user_bytes` decoded as UTF-8 (a ValueError naming the file if it is not text)."""
    data = read_user_bytes(path, what, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{what} {_shown(path)}: not UTF-8 text (byte {exc.start})") from None


def _shown(path) -> str:
    """A path as one printable line: control characters (a newline in a name) escaped."""
    text = str(path)
    return text if text.isprintable() else text.encode("unicode_escape").decode("ascii")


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
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600: give the file the mode open() would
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
    """Delete staging (and replaced) folders of ``out`` whose process no longer runs."""
    for d in list(out.parent.glob(f".{out.name}.stage-*")) + list(out.parent.glob(f".{out.name}.old-*")):
        try:
            pid = int(d.name.split(".stage-" if ".stage-" in d.name else ".old-", 1)[1].split("-", 1)[0])
        except (ValueError, IndexError):
            continue
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
        except (PermissionError, OSError):
            pass  # alive (another user's) or unknowable: leave it


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def is_femgran_output(folder: Path) -> bool:
    """Whether ``folder`` is an output folder femgran wrote (its provenance.json has a manifest)."""
    try:
        rec = json.loads((folder / "provenance.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(rec, dict) and "femgran_version" in rec and isinstance(rec.get("files"), list)


def check_output_folder(out: Path, option: str = "--out") -> None:
    """A ValueError naming ``out`` unless a command may write its folder there (checked before any work).

    ``out`` may be absent (its parent must be creatable and writable), empty, or an
    earlier femgran output (replaced whole); anything else is refused.
    """
    if str(out) in ("", "."):
        raise ValueError(f"{option} must name a new or femgran-written folder, got {str(out)!r}")
    for a in [out, *out.parents]:
        if a.exists() and not a.is_dir():
            what = "is a file" if a == out else f"is under {a}, which is a file"
            raise ValueError(f"{option} {out} {what}: give a folder")
        if a.exists():
            break
    if out.is_dir() and any(out.iterdir()) and not is_femgran_output(out):
        raise ValueError(f"{option} {out} is a folder that femgran did not write (no provenance.json "
                         "manifest): give a new or empty folder")
    base = out.parent if out.parent.exists() else next(a for a in out.parents if a.exists())
    if not os.access(base, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {out}: cannot write in {base}")
    try:  # the permission bits can say yes where nothing can be created (/proc, a read-only mount for root)
        os.rmdir(tempfile.mkdtemp(prefix=".femgran-probe-", dir=base))
    except OSError as exc:
        raise ValueError(f"{option} {out}: cannot create a folder in {base} ({exc.strerror or exc})") from None


def _add_manifest(stage: Path) -> list:
    """List the files of ``stage`` in its provenance.json (``files``, relative paths); returns them."""
    prov = stage / "provenance.json"
    rec = json.loads(prov.read_text()) if prov.is_file() else {"femgran_version": __version__}
    files = sorted({str(f.relative_to(stage)) for f in stage.rglob("*") if f.is_file()} | {"provenance.json"})
    rec["files"] = files
    write_json(prov, rec)
    return files


@contextmanager
def staged_output(out: str | os.PathLike, option: str = "--out"):
    """Yield a staging folder; on success it becomes ``out`` whole (one rename), on error it is deleted.

    The folder is checked first (:func:`check_output_folder`, before any work). A
    command that fails half-way (a solver error, Ctrl-C, SIGTERM) leaves ``out`` as
    it was; on success ``out`` holds exactly this run's files, listed in its
    provenance.json (an earlier femgran output there is replaced, not merged). The
    staging folder's name carries the process id; one left by a killed process
    (SIGKILL) is removed by the next run. Files and folders honour the umask.
    """
    out = Path(out)
    check_output_folder(out, option)
    out.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_stages(out)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.stage-{os.getpid()}-", dir=out.parent))
    try:
        yield stage
        _add_manifest(stage)
        os.chmod(stage, 0o777 & ~_umask())
        old = None
        if out.exists():  # an earlier output (checked above): moved aside, then removed
            old = out.with_name(f".{out.name}.old-{os.getpid()}")
            os.replace(out, old)
        os.replace(stage, out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
