"""Helpers every `edarm` sub-command shares: global options, argument types that refuse bad
input in the user's own words (exit 2, before anything is sent), output-path checks, opening
the arm, progress bars and JSON output."""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import sys

from edarm_config.errors import UsageError

from ..progress import Progress, progress as _progress

__all__ = [
    "add_port_argument",
    "add_json_argument",
    "open_arm",
    "print_json",
    "progress",
    "want_progress",
    "Progress",
    "seconds",
    "hertz",
    "joint_help",
    "check_output_file",
    "check_output_dir",
    "check_plot_file",
    "examples",
]

JSON_SIGNIFICANT_DIGITS = 10  # floats in --json output: binary noise (0.30000000000000004) gone, 1e-10 relative kept


def add_port_argument(parser: argparse.ArgumentParser) -> None:
    """--port URL (a device path, socket://HOST:PORT or sim://NAME); default $EDARM_PORT,
    else the auto-detected Arduino Due. Also accepted before the sub-command."""
    parser.add_argument(
        "--port",
        metavar="URL",
        default=argparse.SUPPRESS,
        help="serial port or pyserial URL (default: $EDARM_PORT, else auto-detect a Due)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        default=argparse.SUPPRESS,
        help="talk to a board whose config hash differs from the local config",
    )


def add_json_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json",
        action="store_true",
        default=argparse.SUPPRESS,
        help='machine-readable output on stdout (errors too: {"error", "code"})',
    )


def add_global_arguments(parser: argparse.ArgumentParser) -> None:
    """The same options on the top-level parser, so `edarm --port URL move …` works too."""
    parser.add_argument(
        "--port",
        metavar="URL",
        default=None,
        help="serial port or pyserial URL (default: $EDARM_PORT, else auto-detect a Due)",
    )
    parser.add_argument(
        "--config", metavar="TOML", default=None, help="robot config (default: the ED-7220C config shipped with edarm)"
    )
    parser.add_argument(
        "--force",
        action="store_true",
        default=False,
        help="talk to a board whose config hash differs from the local config",
    )
    parser.add_argument(
        "--json",
        action="store_true",
        default=False,
        help='machine-readable output on stdout (errors too: {"error", "code"})',
    )


def examples(*lines: str) -> str:
    """An --help epilog: 'examples:' and one command per line."""
    return "examples:\n" + "\n".join(f"  {line}" for line in lines)


# --------------------------------------------------------------------------- argument types


def seconds(text: str) -> float:
    """argparse type: a finite number of seconds > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number of seconds") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"'{text}': must be a number of seconds > 0")
    return value


def hertz(text: str) -> int:
    """argparse type: a whole number of Hz >= 1 (the board's maximum is checked on connect)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number of Hz") from None
    if not (math.isfinite(value) and value >= 1 and value == int(value)):
        raise argparse.ArgumentTypeError(f"'{text}': must be a whole number of Hz >= 1")
    return int(value)


def fraction(text: str) -> float:
    """argparse type: a number in (0, 1]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (math.isfinite(value) and 0 < value <= 1):
        raise argparse.ArgumentTypeError(f"'{text}': must be in (0, 1] (a fraction of the joint's speed limit)")
    return value


@functools.lru_cache(maxsize=1)
def _default_joints() -> tuple:
    try:
        from edarm_config import DEFAULT_CONFIG, load_config

        return tuple((j.name, j.unit) for j in load_config(DEFAULT_CONFIG).joints)
    except Exception:  # a broken default config must not break --help
        return ()


def joint_help(what: str = "joint") -> str:
    """'<what>: base (deg), shoulder (deg), ...' from the default config."""
    joints = _default_joints()
    if not joints:
        return what
    return f"{what}: " + ", ".join(f"{n} ({u})" for n, u in joints)


# --------------------------------------------------------------------------- output paths


def check_output_file(path: str | None, what: str) -> None:
    """UsageError unless `path` can be written (its folder exists and is writable, it is not
    a folder). Run before the arm moves, so a typo costs nothing."""
    if not path:
        return
    if os.path.isdir(path):
        raise UsageError(f"{what} {path}: is a folder, not a file")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UsageError(f"{what} {path}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f"{what} {path}: folder {folder} is not writable")
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise UsageError(f"{what} {path}: file is not writable")


def check_plot_file(path: str | None) -> None:
    if not path:
        return
    check_output_file(path, "plot file")
    from ..plotting import plot_format

    plot_format(path)


def check_output_dir(path: str, what: str = "output folder") -> None:
    """UsageError unless `path` is a writable folder or can be created as one."""
    if os.path.exists(path):
        if not os.path.isdir(path):
            raise UsageError(f"{what} {path}: exists and is not a folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise UsageError(f"{what} {path}: not writable")
        return
    parent = os.path.dirname(os.path.abspath(path))
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent) or not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{what} {path}: cannot be created ({parent} is not a writable folder)")


# --------------------------------------------------------------------------- the arm


def load_local_config(args):
    from edarm_config import DEFAULT_CONFIG, ConfigError, load_config

    try:
        return load_config(getattr(args, "config", None) or DEFAULT_CONFIG)
    except ConfigError as exc:
        raise UsageError(str(exc)) from exc
    except OSError as exc:
        raise UsageError(f"cannot read config: {exc}") from exc


def open_arm(args, **kwargs):
    """Connect as the command line asks (--port, --config, --force). Returns an Arm."""
    from ..arm import connect

    cfg = load_local_config(args)
    return connect(getattr(args, "port", None), config=cfg, force=getattr(args, "force", False), **kwargs)


def want_progress(args) -> bool:
    """Progress bars go to stderr: shown when it is a terminal and --json is off."""
    return sys.stderr.isatty() and not getattr(args, "json", False)


def progress(total, desc: str = "", enabled: bool | None = None, unit: str = "") -> Progress:
    return _progress(total, desc, enabled, unit=unit)


# --------------------------------------------------------------------------- JSON


def _round(v: float) -> float:
    return float(f"{v:.{JSON_SIGNIFICANT_DIGITS}g}")


def _jsonable(obj):
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        np = None
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if np is not None and isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if np is not None and isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, BaseException):
        return type(obj).__name__
    if isinstance(obj, float):
        return _round(obj) if math.isfinite(obj) else None  # JSON has no NaN/inf
    return obj


documents_printed = 0  # JSON documents written to stdout by this process (see edarm.cli._fail)


def print_json(obj, stream=None) -> None:
    """One JSON document; floats rounded to JSON_SIGNIFICANT_DIGITS significant digits."""
    global documents_printed
    if stream is None:
        documents_printed += 1
    stream = stream or sys.stdout
    json.dump(_jsonable(obj), stream, indent=2, sort_keys=False)
    stream.write("\n")
    stream.flush()
