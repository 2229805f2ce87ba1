"""Entry point of the ``ptoid`` command.

Each sub-command lives in its own module of :mod:`pipelines.cli` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a handler
``run(args) -> int``. The handlers are thin: they parse, call the library and print or
write. User errors (:class:`sim.errors.PtoidError`, ``FileNotFoundError``) are printed as one
line without a traceback and give exit code 2.

Building the parser imports only the sub-command modules, which import the library (numpy,
scipy, lmfit, pandas, numba, the readers) inside their handlers: ``ptoid --help`` and
``ptoid --version`` answer at once, and a command pays only for what it uses
(``tests/cli/test_startup.py``).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import warnings
from collections.abc import Sequence
from typing import Any

from pipelines.version import FALLBACK_VERSION, version  # noqa: F401  (re-exported)
from sim.errors import PtoidError

#: Sub-command modules, in the order ``ptoid --help`` lists them.
COMMANDS: tuple[str, ...] = (
    "demo",
    "simulate",
    "modal",
    "fleet",
    "sweep",
    "fatigue",
    "synth",
    "ingest",
    "channels",
    "init_signals",
    "fit",
    "replay",
    "monitor",
    "report",
    "batch",
    "regress",
)


class _VersionAction(argparse.Action):
    """``--version``: like argparse's, but the metadata is read only when asked for."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS,
                 default: Any = argparse.SUPPRESS,
                 help: str = "print the version and exit") -> None:  # noqa: A002
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0,
                         help=help)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        print(f"{parser.prog} {version()}")  # on stdout, as argparse's own action
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The ``ptoid`` argument parser with every available sub-command."""
    parser = argparse.ArgumentParser(
        prog="ptoid",
        description="Torsional dynamics of tractor and machine p.t.o. drivelines.",
    )
    parser.add_argument("--version", action=_VersionAction)
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="say what each step did and how long it took (-vv: more)")
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="no warnings on stderr, only errors (results still print)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"pipelines.cli.{name}").register(sub)
    return parser


class _StderrHandler(logging.StreamHandler):  # type: ignore[type-arg]
    """Writes to whatever ``sys.stderr`` is at the time (a test's capture, a redirect)."""

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr
        super().emit(record)


def _logging(verbose: int, quiet: bool) -> None:
    """The ``ptoid`` logger on stderr: warnings by default, ``-v`` steps and times,
    ``-vv`` details, ``-q`` errors only."""
    level = (logging.ERROR if quiet else logging.WARNING if verbose == 0
             else logging.INFO if verbose == 1 else logging.DEBUG)
    log = logging.getLogger("ptoid")
    log.setLevel(level)
    if not any(isinstance(h, _StderrHandler) for h in log.handlers):
        h = _StderrHandler()
        h.setFormatter(logging.Formatter("ptoid: %(message)s"))
        log.addHandler(h)
    log.propagate = False
    if quiet:
        warnings.simplefilter("ignore")


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ptoid`` with the given arguments and return the exit code."""
    # lmfit warns when a covariance diagonal is negative; the result then says "stderr not
    # estimated", which is what a user needs, not the warning's traceback line
    warnings.filterwarnings("ignore", category=RuntimeWarning, module="lmfit")
    parser = build_parser()
    args = parser.parse_args(argv)
    _logging(args.verbose, args.quiet)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        from pipelines.cli._budget import budget_of

        with budget_of(args):  # --memory-budget, before anything is read
            return int(args.func(args) or 0)
    except (PtoidError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f"ptoid {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head & co.
        return 0
    except KeyboardInterrupt:
        print(f"ptoid {args.command}: interrupted", file=sys.stderr)
        return 130


#: commands that end with a quick exit. Their handlers write and close every output before
#: they return; what the quick exit skips is the interpreter's teardown, which for a fitted
#: 10-minute record (numba's compiled code, lmfit, scipy, half a gigabyte of arrays) takes
#: 0.4-0.6 s, a tenth of the whole command (benchmarks/bench_fit_long.py); for ``ingest``
#: of a 10-minute BLF it is 0.03 s of 0.8 s (benchmarks/bench_cli.py)
QUICK_EXIT = frozenset({"fit", "fatigue", "ingest"})


def entry() -> None:
    """The ``ptoid`` console script: :func:`main` and its exit code.

    For the commands in :data:`QUICK_EXIT` the process then flushes its streams, runs the
    ``atexit`` handlers and leaves with ``os._exit``, without tearing down the interpreter.
    """
    argv = sys.argv[1:]
    rc = main(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    if command in QUICK_EXIT:
        import atexit
        import os

        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe (`| head`): nothing more to say
                pass
        atexit._run_exitfuncs()
        os._exit(rc)
    sys.exit(rc)


if __name__ == "__main__":  # pragma: no cover
    entry()
