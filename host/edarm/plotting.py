"""Plots and CSV files for step tests and recordings. Files are written whole or not at all
(temp file in the same folder, then os.replace)."""

from __future__ import annotations

import contextlib
import os
import tempfile

import numpy as np


@contextlib.contextmanager
def atomic_path(path: str, suffix: str = ""):
    """Yield a temp path next to `path`; rename it over `path` only if the block succeeds."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".edarm-", suffix=suffix or os.path.splitext(path)[1], dir=folder)
    os.close(fd)
    try:
        yield tmp
        # mkstemp makes the file 0600: give it the mode a plain open() would (umask applied).
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def telemetry_columns(data: dict, joint_names) -> dict:
    """CSV columns of recorded telemetry (Arm.record, Scope.arrays): t, tick, then
    <joint>.pos / .ref / .drive for each recorded joint, in config order."""
    columns = {"t": data["t"], "tick": data["tick"]}
    for name in joint_names:
        if name in data:
            for key in ("pos", "ref", "drive"):
                columns[f"{name}.{key}"] = data[name][key]
    return columns


def write_csv(path: str, columns: dict) -> None:
    """columns: name -> 1-D array, all the same length; header row then one row per sample."""
    names = list(columns)
    arrays = [np.asarray(columns[n]) for n in names]
    n = len(arrays[0]) if arrays else 0
    if any(len(a) != n for a in arrays):
        raise ValueError("write_csv: columns differ in length")
    with atomic_path(path, ".csv") as tmp:
        with open(tmp, "w", newline="") as fh:
            fh.write(",".join(names) + "\n")
            for i in range(n):
                fh.write(",".join(_fmt(a[i]) for a in arrays) + "\n")


def _fmt(v) -> str:
    if isinstance(v, (np.integer, int)):
        return str(int(v))
    v = float(v)
    return repr(int(v)) if v.is_integer() and abs(v) < 1e15 else f"{v:.6g}"


def plot_format(path: str) -> str:
    """The file format matplotlib writes for `path`'s extension (png, svg, pdf, ...), or
    UsageError naming the supported ones: checked before anything moves."""
    from matplotlib.backend_bases import FigureCanvasBase

    from edarm_config.errors import UsageError

    ext = os.path.splitext(path)[1].lower().lstrip(".")
    supported = FigureCanvasBase.get_supported_filetypes()
    if ext not in supported:
        raise UsageError(
            f"plot file {path}: unknown image format {'.' + ext if ext else '(no extension)'}; "
            f"use one of {', '.join('.' + e for e in sorted(supported))}"
        )
    return ext


def _figure(**kwargs):
    """A Figure without pyplot: no global backend is selected or changed (a notebook that
    imports edarm keeps its own), and the figure is freed with its last reference."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


class _PyplotFree:
    """The two pyplot calls file-writing code uses, on a bare Figure: nothing selects or
    changes matplotlib's global backend (a notebook importing edarm keeps its own)."""

    @staticmethod
    def subplots(*args, figsize=None, **kwargs):
        fig = _figure(figsize=figsize)
        return fig, fig.subplots(*args, **kwargs)

    @staticmethod
    def close(fig) -> None:
        """Nothing to do: a Figure without pyplot is freed with its last reference."""


pyplot_free = _PyplotFree()


def _plain_counts(ax) -> None:
    """Counts as written (7501, not 1e3 offset +7.5e3)."""
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")


def _save(fig, path: str) -> None:
    fmt = plot_format(path)
    with atomic_path(path, "." + fmt) as tmp:
        fig.savefig(tmp, format=fmt, dpi=100)


def plot_step(path: str, result, title: str | None = None) -> None:
    """Position and reference over time, drive below; metrics in the title."""
    m = result.metrics
    fig = _figure(figsize=(8, 6))
    ax_pos, ax_u = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    ax_pos.plot(result.t, result.r, "--", label="reference")
    ax_pos.plot(result.t, result.y, label="position")
    ax_pos.set_ylabel("counts")
    _plain_counts(ax_pos)
    ax_pos.legend(loc="best")
    ax_pos.grid(True, alpha=0.3)

    def show(v, fmt):
        return "-" if v is None else fmt.format(v)

    ax_pos.set_title(
        title
        or (
            f"{result.joint} step {m['delta_counts']:+g} counts ({result.controller}): rise "
            f"{show(m['rise_time_s'], '{:.3f}')} s, settle {show(m['settling_time_s'], '{:.3f}')} s, "
            f"overshoot {show(m['overshoot_pct'], '{:.1f}')} %, ss error {m['steady_state_error_counts']:+.1f}"
        ),
        fontsize=9,
    )
    ax_u.plot(result.t, result.u, color="tab:red", label="drive")
    ax_u.set_ylabel("drive")
    ax_u.set_xlabel("time (s)")
    ax_u.legend(loc="best", fontsize=8)
    ax_u.grid(True, alpha=0.3)
    fig.tight_layout()
    _save(fig, path)


def plot_record(path: str, data: dict, joints, title: str = "recording") -> None:
    """One panel per joint: position and reference (counts), drive on a twin axis.

    data: as Arm.record() returns it: {"t": array, joint: {"pos", "ref", "drive": arrays}}."""
    joints = list(joints)
    fig = _figure(figsize=(8, 2.2 * len(joints) + 0.8))
    axes = fig.subplots(len(joints), 1, sharex=True, squeeze=False)
    t = data["t"]
    for ax, name in zip(axes[:, 0], joints):
        ax.plot(t, data[name]["ref"], "--", label="ref")
        ax.plot(t, data[name]["pos"], label="pos")
        ax.set_ylabel(f"{name}\ncounts", fontsize=8)
        _plain_counts(ax)
        ax.grid(True, alpha=0.3)
        twin = ax.twinx()
        twin.plot(t, data[name]["drive"], color="tab:red", alpha=0.5, linewidth=0.8, label="drive")
        twin.set_ylim(-1.05, 1.05)
        twin.set_ylabel("drive", fontsize=8)
        lines = ax.get_lines() + twin.get_lines()
        ax.legend(lines, [ln.get_label() for ln in lines], loc="upper right", fontsize=7)
    axes[0, 0].set_title(title, fontsize=9)
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    _save(fig, path)
