"""The Arm API (docs/cli.md, "Library"): what scripts, the CLI and the demo code against.

    from edarm.arm import connect
    with connect("sim://demo") as arm:
        arm.home()
        arm.move({"base": 1000}, wait=True)
        result = arm.step_test("elbow", 500, controller="pd")

Every target is checked against the soft limits of the local config before anything is sent
(UsageError, exit 2): a refused move leaves the arm where it was. Joint names, limits and the
counts <-> degrees map come from config/ed7220c.toml (edarm_config).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import sys
from collections.abc import Callable, Iterable, Mapping

import numpy as np

import edarm_protocol as proto
from edarm_config.errors import BoardRefused, LinkError, UsageError
from .bootstate import remember_boot
from .link import TRANSIT_DAMAGE_CODES, Link
from .metrics import step_metrics
from .ports import resolve_port
from .signals import Terminated
from .status import raise_faults, status_dict, telemetry_arrays  # noqa: F401  (re-exported)

STATUS_POLL_S = 0.02  # status polling while waiting for a move / homing: also keeps the
# board's host watchdog (host_timeout_ms, 1 s) fed, even against an
# emulator running 10x faster than real time
HOMING_KEEPALIVE_S = 0.08  # homing waits on events; a status this often feeds the host watchdog
# (1 s of board time, also from an emulator running 10x real time)
SETTLE_TOLERANCE_COUNTS = 1  # a move is "there" within this many counts
SETTLE_QUIET_S = 0.3  # ... or when the position stopped changing for this long
STEP_PRE_S = 0.05  # telemetry recorded before a step, to find its start
JOG_SEGMENT_S = 0.02  # setpoint spacing of a reduced-speed jog
PROGRESS_SLICE_S = 0.1  # a long wait reports progress this often (port time)


def _default_warn(msg: str) -> None:
    print(f"edarm: warning: {msg}", file=sys.stderr)


@dataclasses.dataclass
class StepResult:
    joint: str
    controller: str
    delta: int
    t: np.ndarray  # seconds since the step
    y: np.ndarray  # position (counts)
    r: np.ndarray  # reference (counts)
    u: np.ndarray  # applied drive (-1..1)
    metrics: dict

    def as_dict(self) -> dict:
        """The `edarm step --json` object."""
        m = self.metrics
        return {
            "joint": self.joint,
            "controller": self.controller,
            "delta_counts": self.delta,
            "rise_time_s": m["rise_time_s"],
            "settling_time_s": m["settling_time_s"],
            "overshoot_pct": m["overshoot_pct"],
            "steady_state_error_counts": m["steady_state_error_counts"],
            "steady_state_error_pct": m["steady_state_error_pct"],
        }


def _load_config(config):
    from edarm_config import DEFAULT_CONFIG, ConfigError, load_config

    if config is None or isinstance(config, (str, os.PathLike)):
        try:
            return load_config(config or DEFAULT_CONFIG)
        except ConfigError as exc:
            raise UsageError(str(exc)) from exc
    return config


def connect(
    url: str | None = None,
    *,
    config=None,
    force: bool = False,
    timeout: float = 5.0,
    warn: Callable[[str], None] | None = None,
    **link_options,
) -> Arm:
    """Open the port (url None => $EDARM_PORT, else the auto-detected Due) and say hello.

    A board whose config hash differs from the local config can be read but not moved
    unless `force` (its limits and gains are not the ones this host checks against).
    """
    cfg = _load_config(config)
    url = sim_url_with_config(resolve_port(url), cfg)
    warn = warn or _default_warn
    link = Link(url, warn=warn, **link_options)
    link.open()
    try:
        hello = link.handshake(timeout=timeout)
        return Arm(link, cfg, hello, force=force, warn=warn)
    except BaseException:
        link.close()
        raise


def sim_url_with_config(url: str, cfg) -> str:
    """An emulated board (sim://) runs the host's robot config, unless the URL names one:
    `edarm --config my.toml --port sim://` then talks to a board built from my.toml."""
    from edarm_config import DEFAULT_CONFIG

    path = getattr(cfg, "path", None)
    if not url.startswith("sim://") or path is None or "config=" in url:
        return url
    try:
        if os.path.samefile(path, DEFAULT_CONFIG):
            return url
    except OSError:
        pass
    from urllib.parse import quote

    return url + ("&" if "?" in url else "?") + "config=" + quote(str(os.path.abspath(path)), safe="/")


@dataclasses.dataclass
class Recording:
    """Telemetry lines captured by Arm.recording()."""

    sample_period_s: float
    lines: list = dataclasses.field(default_factory=list)

    def arrays(self) -> dict:
        return telemetry_arrays(self.lines, self.sample_period_s)


class Arm:
    def __init__(
        self,
        link: Link,
        config,
        hello: proto.Hello,
        *,
        force: bool = False,
        warn: Callable[[str], None] = _default_warn,
    ):
        self.link = link
        self.config = config
        self.force = force
        self.warn = warn
        self._telemetry_hz = 0
        self._compact_telemetry = None  # None: not tried yet; False: the board has only `t` lines
        self._motion_sent = False  # a motion command went out in this session
        self._check_hello(hello)
        remember_boot(link.url, hello, warn)

    # ------------------------------------------------------------------ session

    def close(self) -> None:
        if self.link.port is not None and self._telemetry_hz:
            try:
                self.link.request("telem", 0, timeout=1.0)
            except (LinkError, BoardRefused):
                pass
        self.link.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        # Every way out of a session that sent motion, other than success, stops the arm:
        # Ctrl-C, SIGTERM/SIGHUP (edarm.signals), a timeout, a link or board error.
        if exc_type is not None and (self._motion_sent or issubclass(exc_type, (KeyboardInterrupt, Terminated))):
            if issubclass(exc_type, KeyboardInterrupt):
                why = "interrupted"
            elif issubclass(exc_type, Terminated):
                why = f"terminated by {exc.name}"
            else:
                why = "command failed"
            self.stop_quietly(why)
        self.close()
        return False

    def stop_quietly(self, why: str) -> bool:
        """Send `stop` on the way out of a failed or interrupted command; never raises.

        The interrupted exchange may have left frames of unknown fate, so if the plain
        request fails the link is resynchronised (framed hello) and stop is sent again."""
        if self.link.port is None:
            return False
        for attempt in (0, 1):
            try:
                if attempt:
                    self.link.handshake(timeout=1.0)
                self.link.request("stop", timeout=1.0)
                self.warn(f"{why}: sent stop")
                self._motion_sent = False
                return True
            except (Exception, KeyboardInterrupt, Terminated):
                continue
        self.warn(
            f"{why}: could not send stop (the board's host watchdog stops the motion "
            f"{self.config.board.host_timeout_ms} ms after the last frame)"
        )
        return False

    @property
    def clock(self) -> Callable[[], float]:
        return self.link.clock

    def _check_hello(self, hello: proto.Hello) -> None:
        self.hello = hello
        problems = []
        if hello.config_hash != self.config.config_hash:
            problems.append(
                f"config hash {hello.config_hash} differs from the local config's "
                f"{self.config.config_hash} ({self.config.path})"
            )
        if tuple(hello.joints) != tuple(self.config.joint_names):
            problems.append(
                f"joints {','.join(hello.joints)} differ from the local config's {','.join(self.config.joint_names)}"
            )
        if hello.protocol != proto.PROTOCOL_VERSION:
            problems.append(f"protocol version {hello.protocol}, this host speaks {proto.PROTOCOL_VERSION}")
        self.mismatch = "; ".join(problems)
        if self.mismatch:
            self.warn(
                f"board on {self.link.url}: {self.mismatch}"
                + (" (--force: moving anyway)" if self.force else "; it will not be moved (use --force)")
            )

    def _may_move(self) -> None:
        if self.link.hello is not None and self.link.hello.boot_id != self.hello.boot_id:
            self._check_hello(self.link.hello)  # the board restarted since connect
        if self.mismatch and not self.force:
            raise UsageError(f"refusing to move the board: {self.mismatch}; flash matching firmware or pass --force")

    # ------------------------------------------------------------------ reading

    def info(self) -> dict:
        h = self.link.hello or self.hello
        return {
            "port": self.link.url,
            "firmware": h.firmware,
            "protocol": h.protocol,
            "boot_id": f"{h.boot_id:08x}",
            "reset_cause": h.reset_cause,
            "config_hash": h.config_hash,
            "config_matches": h.config_hash == self.config.config_hash,
            "local_config_hash": self.config.config_hash,
            "sample_period_s": h.sample_period_s,
            "telemetry_max_hz": h.telemetry_max_hz,
            "queue_capacity": h.queue_capacity,
            "joints": list(h.joints),
        }

    def status_raw(self) -> proto.Status:
        return self.link.request("status").status()

    def status(self) -> dict:
        return status_dict(self.status_raw(), self.config, self.hello.sample_period_s, self.hello.queue_capacity)

    def positions(self) -> dict[str, int]:
        return {j.name: j.position for j in self.status_raw().joints}

    # ------------------------------------------------------------------ argument checks

    def _joint(self, name: str):
        return joint_config(self.config, name)

    def _counts(self, name: str, value, unit: str) -> int:
        return to_counts(self.config, name, value, unit)

    def _check_limits(self, name: str, counts: int, what: str = "target") -> None:
        check_limits(self.config, name, counts, what)

    def _targets(self, targets: Mapping[str, float], unit: str) -> dict[str, int]:
        return check_targets(self.config, targets, unit)

    # ------------------------------------------------------------------ motion

    def move(
        self,
        targets: Mapping[str, float],
        unit: str = "counts",
        wait: bool = True,
        timeout: float | None = None,
        progress=None,
    ) -> dict[str, int] | None:
        """Profiled absolute move. With wait: returns the final positions (counts)."""
        counts = self._targets(targets, unit)
        check_timeout(timeout)
        self._may_move()
        self._motion_sent = True
        self.link.request("move", *[f"{n}={c}" for n, c in counts.items()])
        if not wait:
            return None
        if timeout is None:
            timeout = self._move_time(counts) + 5.0
        return self.wait_until_there(counts, timeout=timeout, progress=progress)

    def jog(
        self,
        deltas: Mapping[str, float],
        unit: str = "counts",
        speed: float = 1.0,
        wait: bool = True,
        timeout: float | None = None,
        progress=None,
    ) -> tuple[dict[str, int], dict[str, int] | None]:
        """Relative move: each joint by its delta from its current target (where it was last
        sent), at `speed` (0 < speed <= 1) times its speed limit. speed 1 is the board's own
        profiled move; below 1 the host plans a trapezoid at the reduced speed and streams it
        as timed setpoints (JOG_SEGMENT_S apart). Returns (targets, final positions or None)."""
        if isinstance(speed, bool) or not (isinstance(speed, (int, float)) and 0 < speed <= 1):
            raise UsageError(f"speed must be in (0, 1] (got {speed!r})")
        check_timeout(timeout)
        offsets = {}
        for name, delta in deltas.items():
            offsets[name] = offset_counts(self.config, name, delta, unit)
        if not offsets:
            raise UsageError("no joint given")
        st = self.status_raw()
        start = {n: st.joint(n).target for n in offsets}
        targets = {n: start[n] + d for n, d in offsets.items()}
        for name, c in targets.items():
            self._check_limits(name, c, what="jog target")
        if speed >= 1:
            return targets, self.move(targets, wait=wait, timeout=timeout, progress=progress)
        points = self._jog_points(start, targets, speed)
        self.stream(points, wait=False, timeout=timeout)
        if not wait:
            return targets, None
        budget = timeout if timeout is not None else len(points) * JOG_SEGMENT_S + 10.0
        self.wait_queue_empty(timeout=budget)
        return targets, self.wait_until_there(targets, timeout=10.0, progress=progress)

    def _jog_points(self, start: Mapping[str, int], targets: Mapping[str, int], speed: float) -> list:
        """Timed setpoints of one synchronised trapezoid per joint (each at `speed` x its
        limit, full acceleration), sampled every JOG_SEGMENT_S; all joints end together."""
        plans = {}
        for name in targets:
            m = self._joint(name).motion
            d = targets[name] - start[name]
            v, a = speed * m.max_speed_cps, m.max_accel_cps2
            dist = abs(d)
            if dist < v * v / a:  # triangular: never reaches v
                t_acc = math.sqrt(dist / a) if dist else 0.0
                v_peak, t_total = a * t_acc, 2 * t_acc
            else:
                t_acc, v_peak = v / a, v
                t_total = dist / v + t_acc
            plans[name] = (d, a, t_acc, v_peak, t_total)
        duration = max(p[4] for p in plans.values())
        steps = max(1, math.ceil(duration / JOG_SEGMENT_S))
        points = []
        for k in range(1, steps + 1):
            t = min(k * JOG_SEGMENT_S, duration)
            point = {}
            for name, (d, a, t_acc, v_peak, t_total) in plans.items():
                if t >= t_total:
                    s = abs(d)
                elif t < t_acc:
                    s = 0.5 * a * t * t
                elif t < t_total - t_acc:
                    s = 0.5 * a * t_acc * t_acc + v_peak * (t - t_acc)
                else:
                    left = t_total - t
                    s = abs(d) - 0.5 * a * left * left
                point[name] = int(round(start[name] + math.copysign(min(s, abs(d)), d)))
            points.append((JOG_SEGMENT_S, point))
        return points

    def _move_time(self, counts: Mapping[str, int]) -> float:
        """Time a rest-to-rest trapezoid needs (d/v + v/a), from the current positions."""
        pos = self.positions()
        worst = 0.0
        for name, target in counts.items():
            m = self._joint(name).motion
            d = abs(target - pos.get(name, target))
            v, a = m.max_speed_cps, m.max_accel_cps2
            t = 2 * math.sqrt(d / a) if d < v * v / a else d / v + v / a
            worst = max(worst, t)
        return worst

    def wait_until_there(
        self, counts: Mapping[str, int], timeout: float, progress=None, tolerance: int = SETTLE_TOLERANCE_COUNTS
    ) -> dict[str, int]:
        """Poll status until every joint in `counts` has stopped (profile done) within
        `tolerance` of its target, or has stopped moving for SETTLE_QUIET_S (then its final
        error is for the caller to judge). Faults raise BoardRefused, the timeout LinkError."""
        clock = self.clock
        start = clock()
        events_at_start = self.link.event_count
        first = None
        last_pos: dict[str, int] = {}
        quiet_since = None
        while True:
            st = self.status_raw()
            raise_faults(st, counts)
            js = {j.name: j for j in st.joints}
            pos = {n: js[n].position for n in counts}
            if first is None:
                first = pos
            if progress is not None:
                total = sum(abs(counts[n] - first[n]) for n in counts) or 1
                left = sum(abs(counts[n] - pos[n]) for n in counts)
                progress(max(0.0, total - left), total)
            moving = any(js[n].moving for n in counts)
            there = all(abs(pos[n] - counts[n]) <= tolerance for n in counts)
            now = clock()
            if not moving and there:
                return {j.name: j.position for j in st.joints}
            if not moving and pos == last_pos:
                quiet_since = quiet_since if quiet_since is not None else now
                if now - quiet_since >= SETTLE_QUIET_S:
                    return {j.name: j.position for j in st.joints}
            else:
                quiet_since = None
            last_pos = pos
            self._check_watchdog(events_at_start)
            if now - start > timeout:
                far = ", ".join(f"{n} at {pos[n]} (target {counts[n]})" for n in counts)
                stopped = self.stop_quietly("timeout")
                raise LinkError(f"move did not finish within {timeout:g} s: {far}" + ("; stop sent" if stopped else ""))
            self.link.wait(STATUS_POLL_S)

    def _check_watchdog(self, since: int) -> None:
        """The board's host watchdog fired while we waited: the motion was stopped."""
        events = self.link.events_since(since)
        if any(isinstance(e, proto.Event) and e.name == "watchdog" and e.args[:1] == ("hold",) for e in events):
            raise BoardRefused(
                "the board's host watchdog stopped the motion (no frame for "
                f"{self.config.board.host_timeout_ms} ms): the link or this host stalled"
            )

    def step(self, deltas: Mapping[str, float], unit: str = "counts") -> dict[str, int]:
        """Raw reference jump relative to the current reference (for step tests). Returns the
        absolute targets sent."""
        st = self.status_raw()
        js = {j.name: j for j in st.joints}
        targets = {}
        for name, delta in deltas.items():
            d = (
                self._counts(name, delta, unit)
                if unit == "counts"
                else int(round(float(delta) * self._joint(name).counts_per_unit))
            )
            base = js[name].reference if name in js else 0
            targets[name] = int(base + d)
            self._check_limits(name, targets[name], what="step target")
        self._may_move()
        self._motion_sent = True
        self.link.request("step", *[f"{n}={c}" for n, c in targets.items()])
        return targets

    def home(self, joints: Iterable[str] | None = None, progress=None, timeout: float | None = None) -> dict:
        """Home the given joints (all by default) on their limit switches; waits until done."""
        names = list(joints) if joints else list(self.config.joint_names)
        for n in names:
            self._joint(n)
        if len(set(names)) != len(names):
            raise UsageError("a joint is named twice")
        check_timeout(timeout)
        self._may_move()
        events_at_start = self.link.event_count
        self._motion_sent = True
        self.link.request("home", *([] if joints is None or not list(joints) else names))
        if timeout is None:
            timeout = 4 * max(self._joint(n).homing.timeout_s for n in names) + 5.0
        clock = self.clock
        start = clock()
        # Wait on the board's `event home <joint> done|failed` and `fault` lines; a status
        # every HOMING_KEEPALIVE_S feeds the host watchdog and catches what a reconnect may
        # have lost (the board reports state changes once, docs/protocol.md section 8).
        pending = set(names)
        seen = events_at_start
        last_status = None
        while True:
            new = self.link.events_since(seen)
            seen = self.link.event_count
            failed = [
                e.args[0]
                for e in new
                if isinstance(e, proto.Event) and e.name == "home" and e.args[1:] == ("failed",) and e.args[0] in names
            ]
            faulted = any(isinstance(e, proto.Fault) and (e.scope in names or e.scope == "board") for e in new)
            for e in new:
                if isinstance(e, proto.Event) and e.name == "home" and e.args[1:] == ("done",):
                    pending.discard(e.args[0])
            due = last_status is None or clock() - last_status >= HOMING_KEEPALIVE_S
            if failed or faulted or not pending or due:
                st = self.status_raw()
                last_status = clock()
                js = {j.name: j for j in st.joints}
                failed = [n for n in names if js[n].homing == "failed" or js[n].faults]
                if failed:
                    raise BoardRefused(
                        "homing failed: "
                        + ", ".join(f"{n} ({'/'.join(js[n].fault_names) or js[n].homing})" for n in failed),
                        code="E_FAULT",
                    )
                if st.board_faults & 1:
                    raise BoardRefused("homing aborted: e-stop latched", code="E_ESTOP")
                pending = {n for n in pending if js[n].homing != "homed"}
                if progress is not None:
                    progress(len(names) - len(pending), len(names))
                if not pending and not any(js[n].moving for n in names):
                    # The park move's profile has ended; let the joints settle onto it.
                    final = self.wait_until_there({n: js[n].target for n in names}, timeout=10.0)
                    return {n: final[n] for n in names}
            if clock() - start > timeout:
                stopped = self.stop_quietly("timeout")
                raise LinkError(
                    "homing did not finish within %g s: %s%s"
                    % (
                        timeout,
                        ", ".join(f"{n} {js[n].homing}" for n in names if js[n].homing != "homed"),
                        "; stop sent" if stopped else "",
                    )
                )
            self._check_watchdog(events_at_start)
            self.link.pump()  # one read: returns when a line arrives or after one poll interval

    def set_controller(self, joint: str, kind: str) -> None:
        self._joint(joint)
        if kind not in ("adrc", "pd", "off"):
            raise UsageError(f"controller must be adrc, pd or off (got {kind!r})")
        self._may_move()
        self.link.request("ctl", joint, kind)

    def set_pd_gains(self, joint: str, kp: float, td: float) -> None:
        self._joint(joint)
        for label, v in (("kp", kp), ("td", td)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise UsageError(f"PD {label} must be a finite number >= 0 (got {v!r})")
        self._may_move()
        self.link.request("pd", joint, float(kp), float(td))

    def set_relay(self, joint: str, amplitude: float, hysteresis_counts: float) -> None:
        """Put the joint into relay mode about its reference (Astrom-Hagglund experiment):
        drive +-amplitude, switching when |r - y| exceeds the hysteresis. Leave with
        set_controller()."""
        j = self._joint(joint)
        if not (isinstance(amplitude, (int, float)) and 0 < amplitude <= j.adrc.drive_limit):
            raise UsageError(f"relay amplitude must be in (0, {j.adrc.drive_limit:g}] (got {amplitude!r})")
        if not (
            isinstance(hysteresis_counts, (int, float)) and math.isfinite(hysteresis_counts) and hysteresis_counts >= 0
        ):
            raise UsageError(f"relay hysteresis must be a finite number of counts >= 0 (got {hysteresis_counts!r})")
        self._may_move()
        self._motion_sent = True
        self.link.request("relay", joint, float(amplitude), float(hysteresis_counts))

    def stop(self) -> None:
        self.link.request("stop")

    def estop(self) -> None:
        self.link.request("estop")

    def clear(self) -> None:
        self.link.request("clear")

    # ------------------------------------------------------------------ streaming

    def stream(self, points, progress=None, wait: bool = True, timeout: float | None = None) -> dict:
        """Queue timed setpoints: points = iterable of (duration_s, {name: counts}); each is
        reached duration_s after the previous one. Every point is checked before the first is
        sent. Flow control: never more frames in flight than the board reported free slots,
        so the firmware queue cannot overflow. Returns a summary with the retransmit count."""
        frames = []
        last: dict[str, int] = {}  # previous target per joint, for the speed check
        for i, point in enumerate(points):
            try:
                duration, targets = point
            except (TypeError, ValueError):
                raise UsageError(f"setpoint {i}: expected (duration_s, {{joint: counts}})") from None
            ms = int(round(float(duration) * 1000.0))
            if not 1 <= ms <= 65535:
                raise UsageError(f"setpoint {i}: duration {duration!r} s outside 0.001..65.535 s")
            try:
                counts = self._targets(targets, "counts")
            except UsageError as exc:
                raise UsageError(f"setpoint {i}: {exc}") from None
            for name, c in counts.items():
                # The board refuses (E_VALUE) a segment faster than the joint's speed limit; say
                # so before sending anything. (The first point's start is the board's own.)
                if name in last:
                    limit = self._joint(name).motion.max_speed_cps
                    speed = abs(c - last[name]) * 1000.0 / ms
                    if speed > limit * (1 + 1e-6):
                        raise UsageError(
                            f"setpoint {i}: {name} would move {abs(c - last[name])} counts in "
                            f"{ms} ms ({speed:.0f} counts/s), above its speed limit "
                            f"{limit:g} counts/s; nothing was sent"
                        )
                last[name] = c
            frames.append((ms, [f"{n}={c}" for n, c in counts.items()]))
        if not frames:
            raise UsageError("no setpoints to stream")
        self._may_move()

        # Credit = free slots the board last reported minus setpoints sent since. Every `q`
        # reply carries free=N. With no credit and nothing in flight, the next setpoint goes
        # out alone as a probe: accepted, it reports the new free count; refused (E_QUEUE_FULL,
        # nothing applied) it is sent again later. A probe is always the only frame in flight,
        # so a refusal cannot reorder setpoints; status replies (~420 bytes) are avoided
        # because they rarely survive a noisy link.
        n = len(frames)
        credit_info = [0, 0]  # (q frames sent when the free count was reported, free)
        q_sent = [0]
        next_index = [0]
        probe_out = [False]
        last_probe = [self.clock() - 1.0]
        acked = [0]
        probes = [0]
        refused_probes = [0]
        errors: list = []
        poll_every = max(0.001, min(ms for ms, _ in frames) / 1000.0)
        before = self.link.stats.as_dict()
        started = self.clock()

        def source(in_flight):
            if errors:
                return Link.DONE
            if next_index[0] >= n:
                return None if probe_out[0] else Link.DONE
            credit = credit_info[1] - (q_sent[0] - credit_info[0])
            probe = False
            if credit <= 0:
                if in_flight or self.clock() - last_probe[0] < poll_every:
                    return None
                probe = True
                probe_out[0] = True
                probes[0] += 1
                last_probe[0] = self.clock()
            i = next_index[0]
            next_index[0] += 1
            q_sent[0] += 1
            ms, args = frames[i]
            return ("q", [ms] + args, (i, q_sent[0], probe))

        def on_reply(tag, reply):
            i, k, probe = tag
            if probe:
                probe_out[0] = False
            if isinstance(reply, proto.Err):
                if reply.code == "E_QUEUE_FULL" and probe:
                    refused_probes[0] += 1
                    next_index[0] = i  # nothing applied: send this setpoint again
                    credit_info[:] = [k, 0]
                    return
                errors.append((i, reply))
                return
            acked[0] += 1
            if isinstance(reply, proto.Ok) and "free" in reply.fields and k >= credit_info[0]:
                credit_info[:] = [k, int(reply.fields["free"])]
            if progress is not None:
                progress(acked[0], n)

        self._motion_sent = True
        self.link.exchange(source, on_reply=on_reply, timeout=timeout)
        if errors:
            i, err = errors[0]
            if err.code in TRANSIT_DAMAGE_CODES:
                raise LinkError(
                    f"setpoint {i} reached the board damaged ({err.code}; the CRC missed it): "
                    f"stream stopped, {acked[0]} setpoints were queued, later ones not sent"
                )
            raise BoardRefused(f"setpoint {i} refused: {err}", code=err.code)
        after = self.link.stats.as_dict()
        summary = {
            "setpoints": len(frames),
            "frames": acked[0] + refused_probes[0],  # q frames the board applied (each once)
            "probes": probes[0],
            "refused_probes": refused_probes[0],
            "retransmits": after["retransmits"] - before["retransmits"],
            "go_backs": after["go_backs"] - before["go_backs"],
            "timeouts": after["timeouts"] - before["timeouts"],
            "corrupt_lines": after["corrupt_lines"] - before["corrupt_lines"],
            "send_time_s": self.clock() - started,
        }
        if wait:
            self.wait_queue_empty(timeout=sum(ms for ms, _ in frames) / 1000.0 + 10.0)
            summary["positions"] = self.wait_until_there(last, timeout=10.0)  # settle on the last point
        return summary

    def wait_queue_empty(self, timeout: float) -> proto.Status:
        start = self.clock()
        while True:
            st = self.status_raw()
            raise_faults(st, {j.name: 0 for j in st.joints})
            # queue_free counts free slots; the capacity is in hello (qd's meaning varied).
            if st.queue_free >= self.hello.queue_capacity and not any(j.moving for j in st.joints):
                return st
            if self.clock() - start > timeout:
                stopped = self.stop_quietly("timeout")
                raise LinkError(
                    f"setpoint queue did not drain within {timeout:g} s" + ("; stop sent" if stopped else "")
                )
            self.link.wait(STATUS_POLL_S)

    # ------------------------------------------------------------------ telemetry

    def _telemetry(self, hz: int) -> None:
        """Telemetry at hz (0 = off), compact `T` lines where the board has them (they fit the
        link at the board's maximum rate, docs/protocol.md section 7); a board without them
        refuses the format word (E_SYNTAX / E_VALUE arg=2) and gets the readable lines."""
        if hz and self._compact_telemetry is not False:
            try:
                self.link.request("telem", int(hz), "compact")
                self._compact_telemetry = True
                self._telemetry_hz = int(hz)
                return
            except BoardRefused as exc:
                if self._compact_telemetry or getattr(exc, "code", None) not in ("E_SYNTAX", "E_VALUE"):
                    raise
                self._compact_telemetry = False
        self.link.request("telem", int(hz))
        self._telemetry_hz = int(hz)

    def default_rate(self) -> int:
        return int(min(self.hello.telemetry_max_hz, self.config.board.telemetry_max_hz))

    @contextlib.contextmanager
    def recording(self, rate_hz: float | None = None):
        """Telemetry on for the duration of the `with` block, whatever runs inside it (a
        stream, a step, a wait); the yielded Recording's arrays() gives the data afterwards."""
        rate = self.default_rate() if rate_hz is None else check_rate(rate_hz, self.hello.telemetry_max_hz)
        rec = Recording(self.hello.sample_period_s)
        self.link.telemetry.clear()
        self._telemetry(rate)
        try:
            yield rec
        finally:
            rec.lines = list(self.link.telemetry)  # kept even if switching telemetry off fails
            self._telemetry(0)

    def record(
        self, duration_s: float, rate_hz: float | None = None, progress=None, keep_on_interrupt: bool = False
    ) -> dict:
        """Telemetry for `duration_s` seconds: {"t", "tick", joint: {"pos", "ref", "drive",
        "current", "flags"}} as numpy arrays; t in seconds of board time from the first sample.

        keep_on_interrupt: Ctrl-C (or SIGTERM) ends the recording early and returns what was
        recorded, with "interrupted" set to the exception (the caller re-raises it)."""
        if not (isinstance(duration_s, (int, float)) and 0 < duration_s <= 3600):
            raise UsageError(f"duration must be between 0 and 3600 s (got {duration_s!r})")
        interrupted = None
        with self.recording(rate_hz) as rec:
            try:
                self._wait(duration_s, progress)
            except (KeyboardInterrupt, Terminated) as exc:
                if not keep_on_interrupt:
                    raise
                interrupted = exc
        data = rec.arrays()
        data["interrupted"] = interrupted
        return data

    def step_test(
        self,
        joint: str,
        delta: float,
        controller: str = "adrc",
        duration: float = 2.0,
        rate_hz: float | None = None,
        progress=None,
        restore_controller: bool = False,
    ) -> StepResult:
        """Raw step of `delta` counts on one joint under `controller`, recorded by telemetry;
        metrics via python-control step_info (see edarm.metrics)."""
        return self.step_test_many(
            {joint: delta}, controller, duration, rate_hz, progress=progress, restore_controller=restore_controller
        )[joint]

    def step_test_many(
        self,
        deltas: Mapping[str, float],
        controller: str = "adrc",
        duration: float = 2.0,
        rate_hz: float | None = None,
        progress=None,
        restore_controller: bool = False,
    ) -> dict[str, StepResult]:
        """Raw steps on several joints in one frame (the paper's simultaneous motion), each
        under `controller`; one StepResult per joint, analysed as step_test does.

        restore_controller: select each joint's previous controller again afterwards (what
        `edarm step` does, so `step --controller pd` does not leave the arm under PD); off by
        default, so a sequence of steps (the demo) keeps the controller it chose. A fault
        latched during the step raises BoardRefused (exit 1): its metrics would describe a
        broken run."""
        counts = {}
        for joint, delta in deltas.items():
            self._joint(joint)
            counts[joint] = self._counts(joint, delta, "counts")
            if counts[joint] == 0:
                raise UsageError(f"{joint}: step size must not be 0")
        if not counts:
            raise UsageError("no joint to step")
        if not (isinstance(duration, (int, float)) and 0.1 <= duration <= 600):
            raise UsageError(f"duration must be 0.1..600 s (got {duration!r})")
        st = self.status_raw()
        for joint, delta_counts in counts.items():
            js = st.joint(joint)
            if not js.homed:
                raise BoardRefused(f"{joint} is not homed: run `edarm home {joint}` first", code="E_NOT_HOMED")
            self._check_limits(joint, js.reference + delta_counts, what="step target")
        previous = {joint: st.joint(joint).controller for joint in counts}
        for joint in counts:
            self.set_controller(joint, controller)
        try:
            with self.recording(rate_hz) as rec:
                self.link.wait(STEP_PRE_S)
                targets = self.step(counts)
                self._wait(duration, progress)
            after = self.status_raw()
        finally:
            if restore_controller:
                self._restore_controllers(previous, controller)
        raise_faults(after, counts)  # a fault latched during the step: exit 1, no metrics
        data = rec.arrays()
        results = {}
        for joint, delta_counts in counts.items():
            t, y, r, u = data["t"], data[joint]["pos"], data[joint]["ref"], data[joint]["drive"]
            jumped = np.nonzero(np.abs(r - targets[joint]) < 0.5 * abs(delta_counts))[0]
            if t.size < 5 or jumped.size == 0:
                raise LinkError(f"too little telemetry to analyse the step ({t.size} samples)")
            k0 = max(0, int(jumped[0]) - 1)  # last sample before the jump = the start value
            t, y, r, u = t[k0:] - t[k0], y[k0:], r[k0:], u[k0:]
            metrics = step_metrics(t, y, r, delta=float(delta_counts))
            results[joint] = StepResult(joint, controller, delta_counts, t, y, r, u, metrics)
        return results

    def _restore_controllers(self, previous: Mapping[str, str], current: str) -> None:
        for joint, kind in previous.items():
            if kind == current or kind not in ("adrc", "pd", "off"):
                continue  # a relay experiment is not resumed: the joint stays under `current`
            try:
                self.link.request("ctl", joint, kind)
            except (BoardRefused, LinkError) as exc:
                self.warn(f"could not switch {joint} back to {kind}: {exc}")

    def _wait(self, duration: float, progress=None) -> None:
        """link.wait(duration) in slices, reporting progress(elapsed, duration)."""
        if progress is None:
            self.link.wait(duration)
            return
        start = self.clock()
        end = start + duration
        while True:
            now = self.clock()
            progress(min(now - start, duration), duration)
            if now >= end:
                return
            self.link.wait(min(PROGRESS_SLICE_S, end - now))


# ---------------------------------------------------------------------- argument checks
# Module functions so the CLI can refuse bad input before it opens the port.


def joint_config(config, name: str):
    try:
        return config.joint(name)
    except (KeyError, ValueError):
        raise UsageError(f"unknown joint '{name}' (joints: {', '.join(config.joint_names)})") from None


def to_counts(config, name: str, value, unit: str) -> int:
    """A joint value in counts, or in the joint's unit (unit "deg"/"mm"/"units") -> counts."""
    j = joint_config(config, name)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise UsageError(f"{name}: '{value}' is not a number") from None
    if not math.isfinite(v):
        raise UsageError(f"{name}: {value} is not a finite number")
    if unit == "counts":
        if v != round(v):
            raise UsageError(f"{name}: {value} counts is not a whole number")
        return int(round(v))
    if unit in ("deg", "mm", "units"):
        if unit != "units" and j.unit != unit:
            raise UsageError(f"{name} is measured in {j.unit}, not {unit}")
        return int(round(float(j.to_counts(v))))
    raise UsageError(f"unit must be counts, deg or mm (got {unit!r})")


def offset_counts(config, name: str, delta, unit: str) -> int:
    """A relative joint value (counts, or the joint's unit) -> counts."""
    if unit == "counts":
        return to_counts(config, name, delta, unit)
    j = joint_config(config, name)
    try:
        v = float(delta)
    except (TypeError, ValueError):
        raise UsageError(f"{name}: '{delta}' is not a number") from None
    if not math.isfinite(v):
        raise UsageError(f"{name}: {delta} is not a finite number")
    return int(round(v * j.counts_per_unit))


def check_limits(config, name: str, counts: int, what: str = "target") -> None:
    j = joint_config(config, name)
    lo, hi = j.soft_limits
    if not lo <= counts <= hi:
        lo_u, hi_u = float(j.to_units(lo)), float(j.to_units(hi))
        raise UsageError(
            f"{name} {what} {counts} counts ({float(j.to_units(counts)):.1f} {j.unit}) is "
            f"outside the soft limits {lo}..{hi} counts ({lo_u:g}..{hi_u:g} {j.unit}); "
            "nothing was sent"
        )


def check_timeout(timeout, what: str = "--timeout") -> None:
    """None (the default) or a finite number of seconds > 0."""
    if timeout is None:
        return
    if (
        isinstance(timeout, bool)
        or not isinstance(timeout, (int, float))
        or not (math.isfinite(timeout) and timeout > 0)
    ):
        raise UsageError(f"{what} must be a number of seconds > 0 (got {timeout!r})")


def check_rate(rate_hz, max_hz: float) -> int:
    """A telemetry rate: a whole number of Hz in 1..max_hz."""
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        raise UsageError(f"rate must be a number of Hz (got {rate_hz!r})") from None
    if not (math.isfinite(rate) and rate == int(rate) and 1 <= rate <= max_hz):
        raise UsageError(f"rate must be a whole number of Hz in 1..{max_hz:g} (got {rate_hz!r})")
    return int(rate)


def check_targets(config, targets: Mapping[str, float], unit: str) -> dict[str, int]:
    """Every target converted to counts and inside the soft limits, or UsageError."""
    if not targets:
        raise UsageError("no joint given")
    out = {}
    for name, value in targets.items():
        c = to_counts(config, name, value, unit)
        check_limits(config, name, c)
        out[name] = c
    return out
