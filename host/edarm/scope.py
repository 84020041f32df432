"""Live telemetry plot: position and reference of each joint (counts), drive on a twin axis,
scrolling over the last `window_s` seconds of board time.

    from edarm.arm import connect
    from edarm.scope import Scope
    with connect("sim://") as arm:
        Scope(arm, ["base", "elbow"]).show()          # blocks until the window is closed

`edarm scope` runs it from the command line; in `edarm shell` (IPython with a GUI backend)
`Scope(arm).show(block=False)` keeps the prompt. Scope.update() is the animation step and
does not need a display (tests drive it on a figure that is never shown).
"""

from __future__ import annotations

import collections

import numpy as np

DEFAULT_WINDOW_S = 5.0
FRAME_S = 0.05  # animation interval: telemetry is read (and, on sim://, time advances) per frame


class Scope:
    def __init__(self, arm, joints=None, rate_hz: float | None = None, window_s: float = DEFAULT_WINDOW_S, figure=None):
        from .arm import check_rate, joint_config

        self.arm = arm
        self.joints = list(joints or arm.config.joint_names)
        for j in self.joints:
            joint_config(arm.config, j)
        if not window_s > 0:
            from edarm_config.errors import UsageError

            raise UsageError(f"window must be > 0 s (got {window_s!r})")
        self.window_s = float(window_s)
        self.rate = arm.default_rate() if rate_hz is None else check_rate(rate_hz, arm.hello.telemetry_max_hz)
        keep = int(self.window_s * self.rate * 1.5) + 16
        self.t: collections.deque = collections.deque(maxlen=keep)
        self.data = {j: {k: collections.deque(maxlen=keep) for k in ("pos", "ref", "drive")} for j in self.joints}
        self.recorded: list = []  # every telemetry line seen (for --csv)
        self._tick0 = None
        self._started = False
        self.figure = figure if figure is not None else self._new_figure()
        self._axes()

    # ------------------------------------------------------------------ figure

    def _new_figure(self):
        from matplotlib.figure import Figure

        return Figure(figsize=(9, 1.8 * len(self.joints) + 0.8))

    def _axes(self):
        fig = self.figure
        axes = fig.subplots(len(self.joints), 1, sharex=True, squeeze=False)[:, 0]
        self.lines = {}
        for ax, name in zip(axes, self.joints):
            (ref,) = ax.plot([], [], "--", label="ref")
            (pos,) = ax.plot([], [], label="pos")
            ax.set_ylabel(f"{name}\ncounts", fontsize=8)
            ax.ticklabel_format(axis="y", useOffset=False, style="plain")
            ax.grid(True, alpha=0.3)
            twin = ax.twinx()
            (drive,) = twin.plot([], [], color="tab:red", alpha=0.5, linewidth=0.8, label="drive")
            twin.set_ylim(-1.05, 1.05)
            twin.set_ylabel("drive", fontsize=8)
            ax.legend([ref, pos, drive], ["ref", "pos", "drive"], loc="upper left", fontsize=7)
            self.lines[name] = (ax, ref, pos, drive)
        axes[-1].set_xlabel("board time (s)")
        fig.suptitle(f"edarm scope: {self.arm.link.url} at {self.rate} Hz", fontsize=9)

    # ------------------------------------------------------------------ data

    def start(self) -> None:
        if not self._started:
            self.arm.link.telemetry.clear()
            self.arm._telemetry(self.rate)
            self._started = True

    def stop(self) -> None:
        if self._started:
            self._started = False
            try:
                self.arm._telemetry(0)
            except Exception:  # the port may be gone already: closing must not fail
                pass

    def poll(self, wait_s: float = FRAME_S) -> int:
        """Read telemetry for wait_s seconds of port time; returns the samples added."""
        self.start()
        self.arm.link.wait(wait_s)
        period = self.arm.hello.sample_period_s
        added = 0
        while self.arm.link.telemetry:
            msg = self.arm.link.telemetry.popleft()
            self.recorded.append(msg)
            if self._tick0 is None:
                self._tick0 = msg.tick
            self.t.append((msg.tick - self._tick0) * period)
            by_name = {j.name: j for j in msg.joints}
            for name in self.joints:
                j = by_name.get(name)
                d = self.data[name]
                d["pos"].append(j.position if j else np.nan)
                d["ref"].append(j.reference if j else np.nan)
                d["drive"].append(j.drive if j else np.nan)
            added += 1
        return added

    def update(self, _frame=None):
        """One animation frame: poll, then redraw the last window_s seconds."""
        self.poll()
        artists = []
        if not self.t:
            return artists
        t = np.fromiter(self.t, float)
        lo = t[-1] - self.window_s
        keep = t >= lo
        for name, (ax, ref, pos, drive) in self.lines.items():
            d = self.data[name]
            y_ref = np.fromiter(d["ref"], float)[keep]
            y_pos = np.fromiter(d["pos"], float)[keep]
            ref.set_data(t[keep], y_ref)
            pos.set_data(t[keep], y_pos)
            drive.set_data(t[keep], np.fromiter(d["drive"], float)[keep])
            ax.set_xlim(lo, lo + self.window_s)
            both = np.concatenate([y_ref, y_pos])
            both = both[np.isfinite(both)]
            if both.size:
                span = max(10.0, float(both.max() - both.min()))
                ax.set_ylim(float(both.min()) - 0.1 * span, float(both.max()) + 0.1 * span)
            artists += [ref, pos, drive]
        return artists

    # ------------------------------------------------------------------ GUI

    def show(self, block: bool = True):
        """Open a window (pyplot, the user's GUI backend) animating update(); returns the
        animation (keep a reference when block=False)."""
        import matplotlib
        import matplotlib.pyplot as plt
        from matplotlib.animation import FuncAnimation

        from edarm_config.errors import UsageError

        backend = matplotlib.get_backend().lower()
        if (
            backend in ("agg", "pdf", "ps", "svg", "cairo", "template")
            or backend.startswith("module://matplotlib_inline")
            and block
        ):
            raise UsageError(
                f"no window to draw in (matplotlib backend {backend!r}): run on a desktop, "
                "set MPLBACKEND=TkAgg (or QtAgg), or record to a file with "
                "`edarm record --duration S --csv F --plot F.png`"
            )
        fig = plt.figure(figsize=self.figure.get_size_inches())
        self.figure = fig
        self._axes()
        self.start()
        anim = FuncAnimation(fig, self.update, interval=int(FRAME_S * 1000), blit=False, cache_frame_data=False)
        if block:
            try:
                plt.show()
            finally:
                self.stop()
        else:
            plt.show(block=False)
        return anim

    def arrays(self) -> dict:
        """Everything recorded so far, as Arm.record() returns it."""
        from .status import telemetry_arrays

        return telemetry_arrays(self.recorded, self.arm.hello.sample_period_s)
