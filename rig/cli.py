"""rig: predict, plan and drive a studio lamp rig through its digital twin.

One sub-command per module in :mod:`rig.commands`.

Errors derived from :class:`rig.errors.RigError` are printed as one line on stderr and give
exit status 2 (bad input) or 1 (device or run-time failure); no traceback is shown.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from rig.errors import ConfigError, RigError
from twin.native import StaleBuild

# sub-command name -> module in rig.commands that defines add_arguments(parser) and run(args)
COMMANDS: dict[str, str] = {
    "predict": "rig.commands.predict",
    "plan": "rig.commands.plan",
    "apply": "rig.commands.apply",
    "sim": "rig.commands.sim",
    "run": "rig.commands.run",
    "render": "rig.commands.render",
    "map": "rig.commands.map",
    "calibrate": "rig.commands.calibrate",
    "serve": "rig.commands.serve",
    "fixtures": "rig.commands.fixtures",
    "fixture": "rig.commands.fixture",
    "nodes": "rig.commands.nodes",
}


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; when ``argv`` names a command, only that command's module is imported."""
    wanted = next((a for a in argv or [] if not a.startswith("-")), None)
    parser = argparse.ArgumentParser(prog="rig", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, modname in COMMANDS.items():
        if wanted in COMMANDS and name != wanted:
            sub.add_parser(name)  # not needed by this run: not imported
            continue
        mod = importlib.import_module(modname)
        summary = " ".join((mod.__doc__ or "").strip().split("\n\n")[0].split())
        p = sub.add_parser(name, help=summary,
                           description=mod.__doc__)
        mod.add_arguments(p)
        p.add_argument("--threads", type=int, metavar="N", help="worker threads of the twin "
                       "(default: LAMPRIG_THREADS, else every core)")
        p.set_defaults(_run=mod.run)
    return parser


def start(argv: list[str]) -> argparse.Namespace | int:
    """Check LAMPRIG_NATIVE and LAMPRIG_THREADS, import the command and parse ``argv``: the
    arguments, or an exit status when there is nothing to run."""
    from twin import executor, native

    try:  # before any twin module loads its kernels
        native.mode()
        executor.thread_count()
    except ValueError as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    warnings.simplefilter("ignore", native.StaleBuildWarning)  # said below, in one line
    try:
        args = build_parser(argv).parse_args(argv)
    except StaleBuild as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    if getattr(args, "threads", None) is not None:
        if args.threads < 1:
            print(f"rig: error: --threads: must be >= 1, got {args.threads}", file=sys.stderr)
            return 2
        executor.set_thread_count(args.threads)
    slow = native.missing()
    if slow:
        print(f"rig: note: compiled kernels not built ({', '.join(slow)}): running the numpy "
              "fallback, several times slower; reinstall (pip install .) where a C compiler "
              "is available", file=sys.stderr)
    for why in native.STALE.values():
        print(f"rig: note: {why}; running the numpy fallback meanwhile", file=sys.stderr)
    return args


def main(argv: list[str] | None = None) -> int:
    from rig.interrupts import held

    with held() as hits:  # an import cut short breaks later ones: hold Ctrl-C meanwhile
        args = start(sys.argv[1:] if argv is None else argv)
    if hits:
        print("rig: error: interrupted during start-up; nothing was done", file=sys.stderr)
        return 2
    if isinstance(args, int):
        return args
    try:
        return int(args._run(args) or 0)
    except ConfigError as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    except RigError as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 1
    except StaleBuild as exc:  # a compiled kernel older than the Python (twin/native.py)
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head, less, ...: not an error
        sys.stderr.close()
        return 0
    except KeyboardInterrupt as exc:  # 130 for Ctrl-C, 143 for SIGTERM (128 + signal)
        print("rig: interrupted", file=sys.stderr)
        return getattr(exc, "exit_status", 130)


if __name__ == "__main__":
    sys.exit(main())
