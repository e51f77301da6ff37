"""The ``femgran`` command line: a thin layer over the library.

Every subcommand takes ``--json`` (one JSON object on stdout, nothing else) and
``--out DIR`` (tables, figures and ``provenance.json`` written there, each file
atomically, the folder staged and renamed into place). Exit codes (DESIGN §9):
2 for bad input (a :class:`ValueError` from validating the options, or argparse's
complaint), 1 for a failed computation (:class:`~femgran.errors.ComputationError`
or any other error), 130 when interrupted; a traceback only with ``--debug``.

One module per command group: :mod:`~femgran.cli.lattice` (stiffness,
dispersion, fit-shear), :mod:`~femgran.cli.magnet` (modes, calibrate,
convergence, compliance), :mod:`~femgran.cli.coupling` (substrate, table,
coupled, complex-bands, chain), :mod:`~femgran.cli.force` (force), :mod:`~femgran.cli.run` (run).
Every command's ``--json`` object is built in (``run``'s: checked against) :mod:`~femgran.cli.json_output`,
which holds each command's schema: key, JSON type, unit, meaning.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import signal
import sys
import threading

from .._version import __version__
from ..errors import ComputationError
# _options imports no numpy (nor femgran._io here, which does): `femgran --version` needs none (issue 22)
from ._options import Parser, UsageError, magnet_from_args, setup_from_args

__all__ = ["main", "build_parser", "setup_from_args", "magnet_from_args", "EXIT_BAD_INPUT", "EXIT_FAILED"]

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1
EXIT_INTERRUPTED = 130
#: The reader of stdout closed it (a shell's 128 + SIGPIPE).
EXIT_BROKEN_PIPE = 141


#: Each command-group module and the subcommands it registers. Only the group of the command being run
#: is imported (a lattice command never imports the FEM, a table command never the study); ``--help``
#: without a command builds them all. tests/test_cli.py checks this against what the modules register.
COMMAND_GROUPS = {
    "lattice": ("stiffness", "dispersion", "fit-shear"),
    "magnet": ("modes", "calibrate", "convergence", "compliance"),
    "coupling": ("substrate", "table", "coupled", "complex-bands", "chain"),
    "force": ("force", "force-table"),
    "array_force": ("array-force",),
    "array_force_table": ("array-force-table",),
    "run": ("run",),
}


def _groups_for(argv) -> tuple:
    """The command groups a command line needs: the one of its command, or all (no command, ``--help``)."""
    command = next((a for a in argv if not a.startswith("-")), None)
    for group, commands in COMMAND_GROUPS.items():
        if command in commands:
            return (group,)
    if command is None and "--version" in argv and "--help" not in argv and "-h" not in argv:
        return ()  # the version needs no command at all
    return tuple(COMMAND_GROUPS)


def build_parser(groups=None) -> argparse.ArgumentParser:
    """The argument parser of the ``femgran`` command (``groups``: the command groups to register; all)."""
    parser = Parser(prog="femgran", description="femgran: finite-element magnets under magneto-granular phononic "
                    "crystals. Every command takes --json (one JSON object on stdout) and --out DIR (tables, "
                    "figures, provenance.json); exit 2 for bad input, 1 for a failed computation.")
    parser.add_argument("--version", action="version", version=f"femgran {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for group in COMMAND_GROUPS if groups is None else groups:
        importlib.import_module(f".{group}", __name__).register(sub)
    return parser


def _finite_floats(args) -> None:
    """Every number given, alone or in a list (--f-range-Hz LO HI N, --f-Hz ...), must be finite."""
    for k, v in vars(args).items():
        values = v if isinstance(v, (list, tuple)) else [v]
        for x in values:
            if isinstance(x, float) and not math.isfinite(x):
                raise ValueError(f"--{k.replace('_', '-')} must be finite, got {x}")


def _terminate_as_interrupt() -> None:
    """SIGTERM (a killed run) unwinds like Ctrl-C, so staged outputs are removed."""
    if threading.current_thread() is not threading.main_thread():
        return

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, handler)
    except (ValueError, OSError):  # pragma: no cover - not the main interpreter thread
        pass


def _one_line(message) -> str:
    """``message`` on one printable line: a newline in a file name must not split the error."""
    text = str(message)
    return text if text.isprintable() else "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _run_command(args):
    """Run the parsed command, its --out folder staged and renamed into place when it succeeds."""
    from .._io import staged_output  # numpy: only once a command runs

    if args.out is not None and not getattr(args, "dry_run", False):
        args.final_out = args.out
        with staged_output(args.final_out, force=getattr(args, "force", False)) as stage:
            args.out = stage
            return args.func(args)
    args.out = None
    return args.func(args)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 ok, 1 failed computation, 2 bad input, 130 interrupted)."""
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        args = build_parser(_groups_for(argv)).parse_args(argv)
        _finite_floats(args)
        _terminate_as_interrupt()
        result = _run_command(args)
        if args.json:
            from .._io import to_json  # numpy: only once a command has run

            print(to_json(result))
        elif getattr(args, "epilogue", None):
            print(args.epilogue)
        return 0
    except UsageError as exc:
        print(_one_line(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("femgran: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader went away (`femgran run --dry-run | head`): stop quietly, as cat does
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except ComputationError as exc:
        if debug:
            raise
        print(f"femgran: failed: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILED
    except ValueError as exc:
        if debug:
            raise
        print(f"femgran: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # a failed computation of another kind
        if debug:
            raise
        print(f"femgran: failed: {type(exc).__name__}: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
