"""Waypoint files (.csv, .toml) for `edarm traj` (format: docs/kinematics.md,
"Trajectory files").  Any problem is one TrajectoryError line naming the file and place."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kinematics import ARM_JOINTS
from .errors import TrajectoryError
from .profiles import PROFILES

CARTESIAN_COLUMNS = ("x", "y", "z", "pitch", "roll")
TIME_COLUMNS = ("t", "time")
EXTRA_JOINTS = ("gripper",)


@dataclass
class PointsFile:
    """Waypoints read from a CSV or TOML file (docs/kinematics.md, "Trajectory files").

    space "joint": `values` (m, len(names)) in degrees (gripper in mm); space "cartesian":
    `values` (m, 5) = x, y, z [mm], pitch, roll [deg], NaN where the file leaves pitch/roll
    out (the previous point's value, or the arm's own, is kept).  `times` (m,) or None.
    """

    path: str
    space: str
    names: tuple
    values: np.ndarray
    times: np.ndarray | None = None
    profile: str | None = None
    linear: bool | None = None


def read_points_file(path) -> PointsFile:
    """Parse a .csv or .toml waypoint file; any problem is one TrajectoryError line naming it."""
    import pathlib

    p = pathlib.Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise TrajectoryError(f"{p}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise TrajectoryError(f"{p}: not UTF-8 text") from None
    suffix = p.suffix.lower()
    if suffix == ".csv":
        pf = _parse_csv(str(p), text)
    elif suffix == ".toml":
        pf = _parse_toml(str(p), text)
    else:
        raise TrajectoryError(f"{p}: unknown file type {p.suffix!r}; use .csv or .toml")
    if len(pf.values) < 1:
        raise TrajectoryError(f"{p}: no points")
    if pf.times is not None and (np.any(np.diff(pf.times) <= 0) or pf.times[0] < 0):
        raise TrajectoryError(f"{p}: point times must be >= 0 and strictly increasing")
    return pf


def _classify(path, where, cols):
    cols = tuple(cols)
    unknown = [c for c in cols if c not in ARM_JOINTS + EXTRA_JOINTS + CARTESIAN_COLUMNS + TIME_COLUMNS]
    if unknown:
        raise TrajectoryError(
            f"{path}:{where}: unknown column {unknown[0]!r} (joint columns: "
            f"{', '.join(ARM_JOINTS + EXTRA_JOINTS)}; Cartesian: {', '.join(CARTESIAN_COLUMNS)}; "
            f"optional time)"
        )
    dup = [c for c in cols if cols.count(c) > 1]
    if dup:
        raise TrajectoryError(f"{path}:{where}: column {dup[0]!r} appears twice")
    has_joint = any(c in ARM_JOINTS + EXTRA_JOINTS for c in cols)
    has_cart = any(c in CARTESIAN_COLUMNS for c in cols)
    if has_joint and has_cart:
        raise TrajectoryError(f"{path}:{where}: mixes joint and Cartesian columns; use one kind per file")
    if has_joint:
        missing = [c for c in ARM_JOINTS if c not in cols]
        if missing:
            raise TrajectoryError(
                f"{path}:{where}: joint file without column {missing[0]!r} (needs {', '.join(ARM_JOINTS)})"
            )
        return "joint", ARM_JOINTS + tuple(c for c in EXTRA_JOINTS if c in cols)
    if has_cart:
        missing = [c for c in ("x", "y", "z") if c not in cols]
        if missing:
            raise TrajectoryError(f"{path}:{where}: Cartesian file without column {missing[0]!r}")
        return "cartesian", CARTESIAN_COLUMNS
    raise TrajectoryError(f"{path}:{where}: no joint or Cartesian columns")


def _number(path, where, col, text):
    try:
        v = float(text)
    except ValueError:
        raise TrajectoryError(f"{path}:{where}: column {col!r}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise TrajectoryError(f"{path}:{where}: column {col!r}: {text!r} is not finite")
    return v


def _parse_csv(path, text) -> PointsFile:
    import csv

    header, header_line, rows = None, 0, []
    for lineno, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        cells = [c.strip() for c in next(csv.reader([line]))]
        if header is None:
            header, header_line = [c.lower() for c in cells], lineno
            continue
        if len(cells) != len(header):
            raise TrajectoryError(
                f"{path}:{lineno}: expected {len(header)} values ({', '.join(header)}), got {len(cells)}"
            )
        rows.append((lineno, cells))
    if header is None:
        raise TrajectoryError(f"{path}: empty file (needs a header line, e.g. x,y,z,pitch)")
    space, names = _classify(path, header_line, header)
    tcol = next((c for c in TIME_COLUMNS if c in header), None)
    values = np.full((len(rows), len(names)), np.nan)
    times = np.zeros(len(rows)) if tcol else None
    for r, (lineno, cells) in enumerate(rows):
        for col, cell in zip(header, cells):
            if col == tcol:
                times[r] = _number(path, lineno, col, cell)
            elif cell == "" and col in ("pitch", "roll"):
                continue  # keep the previous value
            else:
                values[r, names.index(col)] = _number(path, lineno, col, cell)
    return PointsFile(path, space, names, values, times)


def _parse_toml(path, text) -> PointsFile:
    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TrajectoryError(f"{path}: {str(exc).splitlines()[0]}") from None
    unknown = sorted(set(data) - {"profile", "linear", "point"})
    if unknown:
        raise TrajectoryError(f"{path}: unknown key {unknown[0]!r} (keys: profile, linear, [[point]])")
    profile = data.get("profile")
    if profile is not None and profile not in PROFILES:
        raise TrajectoryError(f"{path}: profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    linear = data.get("linear")
    if linear is not None and not isinstance(linear, bool):
        raise TrajectoryError(f"{path}: linear must be true or false, got {linear!r}")
    points = data.get("point")
    if not isinstance(points, list) or not points:
        raise TrajectoryError(f"{path}: needs one or more [[point]] tables")
    space = None
    rows, times = [], []
    for i, pt in enumerate(points):
        where = f"point[{i}]"
        if not isinstance(pt, dict):
            raise TrajectoryError(f"{path}: {where} must be a table")
        bad = sorted(set(pt) - {"joints", "gripper", "position", "pitch", "roll", "time"})
        if bad:
            raise TrajectoryError(f"{path}: {where}: unknown key {bad[0]!r}")
        kind = "joint" if "joints" in pt else "cartesian" if "position" in pt else None
        if kind is None:
            raise TrajectoryError(f"{path}: {where}: needs joints = [5 angles] or position = [x, y, z]")
        if "joints" in pt and "position" in pt:
            raise TrajectoryError(f"{path}: {where}: give joints or position, not both")
        if space is None:
            space = kind
        elif kind != space:
            raise TrajectoryError(f"{path}: {where}: mixes joint and Cartesian points; use one kind per file")
        if kind == "joint":
            vals = _toml_list(path, where, "joints", pt["joints"], 5)
            if "gripper" in pt:
                vals.append(_toml_num(path, where, "gripper", pt["gripper"]))
            if set(pt) & {"pitch", "roll"}:
                raise TrajectoryError(f"{path}: {where}: pitch/roll belong to Cartesian points")
        else:
            vals = _toml_list(path, where, "position", pt["position"], 3)
            vals += [_toml_num(path, where, k, pt[k]) if k in pt else math.nan for k in ("pitch", "roll")]
            if "gripper" in pt:
                raise TrajectoryError(f"{path}: {where}: gripper goes with joint points")
        rows.append(vals)
        times.append(_toml_num(path, where, "time", pt["time"]) if "time" in pt else None)
    if any(t is None for t in times) and not all(t is None for t in times):
        raise TrajectoryError(f"{path}: give a time for every point or for none")
    if space == "joint":
        lens = {len(r) for r in rows}
        if len(lens) > 1:
            raise TrajectoryError(f"{path}: give gripper for every joint point or for none")
        names = ARM_JOINTS + (("gripper",) if lens == {6} else ())
    else:
        names = CARTESIAN_COLUMNS
    tt = None if times[0] is None else np.array(times, dtype=float)
    return PointsFile(path, space, names, np.array(rows, dtype=float), tt, profile, linear)


def _toml_num(path, where, key, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise TrajectoryError(f"{path}: {where}: {key} must be a finite number, got {v!r}")
    return float(v)


def _toml_list(path, where, key, v, n):
    if not isinstance(v, list) or len(v) != n:
        raise TrajectoryError(f"{path}: {where}: {key} must be a list of {n} numbers, got {v!r}")
    return [_toml_num(path, where, key, x) for x in v]
