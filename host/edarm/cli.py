# PYTHON_ARGCOMPLETE_OK
"""`edarm` command line: one argparse tree assembled from the modules in edarm.commands."""

from __future__ import annotations

import argparse
import importlib
import sys

from . import __version__
from edarm_config.errors import EXIT_LINK, EXIT_USAGE, EdarmError, UsageError
from .signals import Terminated, signals_raise

# Each module adds its own sub-commands; keep the list in the order `edarm --help` shows.
COMMAND_MODULES = (
    "edarm.commands.board",  # ports, info, status, home, move, jog, step, record, stop, estop, clear, flash
    "edarm.commands.tuning",  # ctl, pd, relay
    "edarm.commands.lab",  # shell, scope
    "edarm.commands.demo",  # demo
    "edarm.commands.identify",  # identify JOINT (b0, friction from a relay experiment)
    "edarm.commands.kinematics",  # fk, ik, goto, traj
    "edarm.commands.kin",  # kin bench / kin demo (the other manipulators, docs/robots.md)
)

EXIT_CODES_TEXT = (
    "exit codes: 0 ok, 1 the board refused or faulted, 2 bad usage or input (nothing "
    "sent), 3 link failure, busy port or timeout (stop sent), 130 Ctrl-C, 143 SIGTERM, "
    "129 SIGHUP (stop sent first)."
)


class ArgumentError(UsageError):
    """argparse's complaint, raised instead of printed so --json can report it too."""

    def __init__(self, message: str, usage: str):
        super().__init__(message)
        self.usage = usage


class Parser(argparse.ArgumentParser):
    """argparse, but errors raise ArgumentError (exit 2) and help keeps the examples' layout."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message):
        raise ArgumentError(f"{self.prog}: {message}", self.format_usage())


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="edarm",
        description="Host tool for the ED-7220C retrofit controller (Arduino Due + L298).",
        epilog=EXIT_CODES_TEXT + "\n\nexamples:\n"
        "  edarm --port sim:// status              one-shot emulated board (homed)\n"
        "  edarm-sim serve --tcp 127.0.0.1:5555 &  one emulated board for many commands\n"
        "  edarm --port socket://127.0.0.1:5555 home\n"
        "  edarm move base=1000 --wait             the Due found by its USB id",
    )
    parser.add_argument("--version", action="version", version=f"edarm {__version__}")
    from .commands.common import add_global_arguments

    add_global_arguments(parser)  # --port, --config, --force, --json also before the command
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def _autocomplete(parser) -> None:
    """Shell completion when argcomplete is installed (`eval "$(register-python-argcomplete edarm)"`)."""
    try:
        import argcomplete
    except ImportError:
        return
    argcomplete.autocomplete(parser)


def _wants_json(argv) -> bool:
    return "--json" in (sys.argv[1:] if argv is None else argv)


def main(argv: list[str] | None = None) -> int:
    from .commands import common

    common.documents_printed = 0
    parser = build_parser()
    _autocomplete(parser)
    with signals_raise():
        try:
            args = parser.parse_args(argv)
            if not getattr(args, "func", None):
                parser.print_help(sys.stderr)
                return EXIT_USAGE
            return int(args.func(args) or 0)
        except EdarmError as exc:
            if isinstance(exc, ArgumentError):
                if not _wants_json(argv):
                    sys.stderr.write(exc.usage)
                return _fail(argv, str(exc), exc.exit_code, prefix="")
            return _fail(argv, str(exc), exc.exit_code, board_code=getattr(exc, "code", None))
        except BrokenPipeError:  # stdout closed early (`edarm ... | head`): not a link failure
            import os

            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
        except OSError as exc:  # serial.SerialException included: the port went away mid-command
            return _fail(argv, f"link failure: {exc}", EXIT_LINK)
        except KeyboardInterrupt:
            return _fail(argv, "interrupted", 130)
        except Terminated as exc:
            return _fail(argv, f"terminated by {exc.name}", exc.exit_code)


def _fail(argv, message: str, code: int, prefix: str = "edarm: ", board_code=None) -> int:
    """The message on stderr; with --json also {"error", "code"} on stdout, unless the
    command already wrote its JSON document (then the exit code tells)."""
    from .commands import common

    print(f"{prefix}{message}", file=sys.stderr)
    if _wants_json(argv) and common.documents_printed == 0:
        print_json = common.print_json

        doc = {"error": message, "code": code}
        if board_code:
            doc["board_code"] = board_code
        try:
            print_json(doc)
        except (BrokenPipeError, ValueError):
            pass
    return code


if __name__ == "__main__":
    sys.exit(main())
