"""The emulated board: the firmware core's SIL library + the native plant + the USB link,
on a virtual clock that only this object advances.

    emu = Emulator(seed=1, faults=["encoder_stuck:elbow@2.0"])
    emu.host_open()                  # the host opens the port (DTR up)
    emu.host_write(b"hello\\n")
    line = emu.read_until(b"\\n", timeout_s=0.5)   # runs virtual time until a line arrives
    emu.clock()                      # virtual seconds since power-up

Everything is deterministic for a seed: plant noise, fault timing, serial faults, boot ids
(without a seed the boot ids are drawn from the OS, the rest uses seed 0).
"""

from __future__ import annotations

import ctypes
import heapq
import math
import os
import pathlib
import random
import time
from ctypes import c_float, c_uint8, c_void_p

from . import plant as plant_mod
from . import sil_abi
from .faults import Fault, FaultSpecError, parse_faults
from .native_build import NativeBuildError
from .params import DEFAULT_PARAMS, ParamsError, PlantParams, load_params
from .sil_abi import RESET_POWER_ON, RESET_SOFTWARE, RESET_USER, RESET_WATCHDOG, SIL_ABI_VERSION  # noqa: F401

PROBE_FIELDS = (
    "position",
    "reference",
    "drive",
    "z1",
    "z2",
    "z3",
    "faults",
    "controller",
    "flags",
    "homing",
    "board_faults",
)
LOG_JOINT_COLUMNS = (
    "pos_counts",
    "encoder",
    "speed_cps",
    "switch",
    "current_a",
    "mode",
    "duty",
    "jammed",
    "fw_reference",
    "fw_drive",
    "fw_z3",
    "fw_faults",
)
NEVER = 1 << 62
BLOCKED_WRITE_LIMIT_S = 60.0  # a blocking write gives up after the board took nothing this long


class SimError(Exception):
    """The emulator cannot start or run (bad input: the CLI exits 2). One-line message."""


def _sil_library():
    return sil_abi.load_sil()


def _fn_address(fn) -> int:
    return ctypes.cast(fn, c_void_p).value


class _Event:
    __slots__ = ("tick", "order", "action", "label")

    def __init__(self, tick, order, action, label):
        self.tick, self.order, self.action, self.label = tick, order, action, label

    def __lt__(self, other):
        return (self.tick, self.order) < (other.tick, other.order)


class Emulator:
    def __init__(
        self,
        config=None,
        params: PlantParams | str | pathlib.Path | None = None,
        *,
        seed: int | None = None,
        faults=(),
        log_path=None,
        on_event=None,
        fidelity=None,
    ):
        """seed: every random choice (plant noise, serial faults, boot ids) follows it. None:
        the plant and fault streams use seed 0, but each boot draws a fresh boot id from the
        OS (two emulators started one after the other are told apart, like two power-ups of
        a real board); pass a seed for byte-identical sessions.

        fidelity: plant fidelity options on top of the parameter file's [fidelity] table: a
        preset ("ideal", "realistic"), a spec "realistic,backlash_counts=4,backlash_counts.elbow=0"
        or a mapping (PlantParams.with_fidelity; docs/emulator.md "Fidelity options")."""
        if config is None or isinstance(config, (str, pathlib.Path)):
            from edarm_config import ConfigError, DEFAULT_CONFIG, load_config

            try:
                config = load_config(config or DEFAULT_CONFIG)
            except ConfigError as exc:
                raise SimError(str(exc)) from None
        self.config = config
        if not isinstance(params, PlantParams):
            try:
                params = load_params(params or DEFAULT_PARAMS, joint_names=config.joint_names)
            except ParamsError as exc:
                raise SimError(str(exc)) from None
        if fidelity:
            try:
                params = params.with_fidelity(fidelity)
            except (ParamsError, ValueError) as exc:
                raise SimError(str(exc)) from None
        self.params = params
        self.seed = 0 if seed is None else int(seed)
        self.names = config.joint_names
        self.dt = config.board.sample_period_s
        self.on_event = on_event  # callable(str) for human-readable events (CLI: stderr)
        vbus = config.board.supply_voltage_v - params.bridge_drop_v
        if vbus <= 0:
            raise SimError(
                f"{params.path}: drive.bridge_drop_v: {params.bridge_drop_v:g} V leaves no voltage "
                f"from the {config.board.supply_voltage_v:g} V supply"
            )
        try:
            fault_list = parse_faults(faults, self.names)
        except FaultSpecError as exc:
            raise SimError(str(exc)) from None
        try:
            self._lib = _sil_library()
        except (NativeBuildError, OSError, sil_abi.AbiError) as exc:
            raise SimError(f"firmware SIL library: {exc}") from None
        period = float(self._lib.edarm_sil_sample_period())
        if not math.isclose(period, self.dt, rel_tol=1e-6):
            raise SimError(
                f"firmware sample period {period:g} s differs from the config's {self.dt:g} s "
                "(rebuild the firmware from this config)"
            )
        self.firmware_config_hash = self._lib.edarm_sil_config_hash().decode()
        self.warnings = []
        if self.firmware_config_hash != config.config_hash:
            self.warnings.append(
                f"firmware was built from config hash {self.firmware_config_hash}, "
                f"the emulator loaded {config.config_hash}"
            )
        try:
            self.plant = plant_mod.Plant(config, params, seed=self.seed)
        except (NativeBuildError, ParamsError) as exc:
            raise SimError(str(exc)) from None

        # link state (host side buffers live here; the board's rings live in the SIL)
        self.link = plant_mod.Link()
        self.link.rx_per_tick = params.usb_bytes_per_frame * self.dt / 0.001
        self.link.tx_per_tick = params.usb_bytes_per_frame * self.dt / 0.001
        self.link.stop_byte = -1
        self._tx = bytearray(params.host_buffer_bytes)
        self._tx_c = (c_uint8 * len(self._tx)).from_buffer(self._tx)
        self.link.tx_buf = ctypes.addressof(self._tx_c)
        self.link.tx_cap = len(self._tx)
        self._rx = bytearray()
        self._host_open = False
        self._closed_at_tick = -1
        self._link_up = True
        self._serial_faults: list[Fault] = []
        self._serial_rng = random.Random(f"edarm-sim serial {self.seed}")
        self._boot_rng = random.Random(f"edarm-sim boot {self.seed}" if seed is not None else os.urandom(16))

        self.native_wall_s = 0.0  # wall time spent inside the native runner (firmware + plant)
        self._events: list[_Event] = []
        self._order = 0
        self.active_faults: list[Fault] = []
        self.event_log: list[tuple[float, str]] = []
        self._sil = None
        self.board = plant_mod.Board()
        self.state = "off"
        self.boot_id = 0
        self.boots = 0
        self._log_path = None
        if log_path:
            self.open_log(log_path)
        try:
            self._boot(RESET_POWER_ON)
        except SimError:
            self.plant.log_close()  # leave no half-written log behind
            if self._log_path is not None:
                partial = pathlib.Path(self._log_path)
                partial.with_name(partial.name + ".partial").unlink(missing_ok=True)
                self._log_path = None
            raise
        for f in fault_list:
            self.schedule_fault(f)

    # ------------------------------------------------------------------ time
    def clock(self) -> float:
        """Virtual seconds since power-up."""
        return self.plant.tick * self.dt

    @property
    def tick(self) -> int:
        return self.plant.tick

    def ticks_for(self, seconds: float) -> int:
        return max(0, int(math.ceil(seconds / self.dt - 1e-6)))

    # ------------------------------------------------------------------ board life cycle
    def _note(self, text: str) -> None:
        self.event_log.append((self.clock(), text))
        if self.on_event:
            self.on_event(f"[{self.clock():9.3f} s] {text}")

    def _boot(self, cause: int) -> None:
        self.boot_id = self._boot_rng.getrandbits(32) | 1
        sil = self._lib.edarm_sil_create(self.boot_id, cause)
        if not sil:
            raise SimError("firmware SIL: no free board instance (too many emulators in this process)")
        self._sil = sil
        self.plant.board_reset()
        lib = self._lib
        self.board.sil = sil
        self.board.tick = _fn_address(lib.edarm_sil_tick)
        self.board.receive = _fn_address(lib.edarm_sil_receive)
        self.board.transmit = _fn_address(lib.edarm_sil_transmit)
        self.board.probe = _fn_address(lib.edarm_sil_probe)
        self.state = "running"
        self.boots += 1
        self._note(f"boot id {self.boot_id:08x} cause {('power_on', 'watchdog', 'software', 'user')[cause]}")

    def _shutdown_board(self) -> None:
        if self._sil:
            self._lib.edarm_sil_destroy(self._sil)
        self._sil = None
        self.board = plant_mod.Board()  # all NULL: the plant's bridges coast
        self.state = "off"

    def enter_bootloader(self) -> None:
        """What a 1200-baud touch does on the Due's native port: the SAM jumps to its ROM boot
        loader (silent on this port), then the new sketch starts with reset cause software."""
        if self.state == "bootloader":
            return
        self._shutdown_board()
        self.state = "bootloader"
        self._rx.clear()
        self.link.tx_len = 0
        self._note(f"1200-baud touch: boot loader for {self.params.bootloader_dwell_s:g} s")
        self._schedule(
            self.tick + max(1, self.ticks_for(self.params.bootloader_dwell_s)),
            lambda: self._boot(RESET_SOFTWARE),
            "reboot",
        )

    def reset(self, cause: int = RESET_USER) -> None:
        """Press the reset button (or a power cycle with cause power_on)."""
        self._shutdown_board()
        self._rx.clear()
        self.link.tx_len = 0
        self._boot(cause)

    def close(self) -> None:
        self.close_log()
        self._shutdown_board()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    # ------------------------------------------------------------------ host side of the port
    @property
    def host_connected(self) -> bool:
        return self._host_open and self._link_up

    def host_open(self) -> None:
        """The host opens the port (DTR asserted): the board may now write. A reopen right
        after a close first lets one control period pass with the port closed: on the Due
        a close and an open are separate USB control requests, so the board always sees
        DTR drop in between (the new host gets its own hello)."""
        if not self._host_open:
            if self._closed_at_tick == self.tick and self.state == "running":
                self.run(1)
            self._host_open = True
            self._sync_connected()

    def host_close(self, baudrate: int | None = None) -> None:
        """The host closes the port. At 1200 baud this is the Due's reset-to-boot-loader touch."""
        if self._host_open:
            self._host_open = False
            self._closed_at_tick = self.tick
            self._rx.clear()  # the OS drops what the host had not yet sent ...
            self.link.tx_len = 0  # ... and what it had not yet read
            self._sync_connected()
        if baudrate == 1200:
            self.enter_bootloader()

    def _sync_connected(self) -> None:
        self.link.host_connected = int(self.host_connected)

    def host_write(self, data: bytes) -> int:
        """Bytes the host writes; they reach the board at the link's byte rate. The host's
        output buffer holds `link.host_write_buffer_bytes`: returns how many bytes it took
        (fewer than len(data) when it is full; the caller waits, as a blocking CDC write
        does while the device NAKs, and writes the rest later)."""
        if not data:
            return 0
        if not self.host_connected or self.state != "running":
            return len(data)  # nobody listening: lost, like a write to an unplugged board
        room = self.host_write_room
        if room <= 0:
            return 0
        taken = bytes(data[:room])
        self._rx += self._apply_serial_faults(taken, "rx") if self._serial_faults else taken
        return len(taken)

    @property
    def host_write_room(self) -> int:
        """Free bytes in the host's output buffer towards the board."""
        return max(0, self.params.host_write_buffer_bytes - len(self._rx))

    def write_blocking(self, data: bytes, timeout_s: float | None = None) -> int:
        """Write all of `data`, letting virtual time pass while the host's output buffer is
        full (at most timeout_s; None: no limit while the board takes bytes). Returns the
        bytes written (fewer only when the timeout expired or the board stopped taking)."""
        data = bytes(data)
        done = self.host_write(data)
        deadline = None if timeout_s is None else self.tick + self.ticks_for(timeout_s)
        stalled = 0
        while done < len(data):
            if deadline is not None and self.tick >= deadline:
                break
            before = len(self._rx)
            self.run(1)
            stalled = stalled + 1 if len(self._rx) >= before else 0
            if deadline is None and stalled > self.ticks_for(BLOCKED_WRITE_LIMIT_S):
                break  # the board took nothing for that long: give up rather than hang
            done += self.host_write(data[done:])
        return done

    def discard_pending(self) -> None:
        """Drop host bytes not yet taken by the board (the host's output buffer)."""
        self._rx.clear()

    @property
    def pending_to_board(self) -> int:
        return len(self._rx)

    @property
    def in_waiting(self) -> int:
        return int(self.link.tx_len)

    def host_read(self, size: int | None = None) -> bytes:
        n = int(self.link.tx_len) if size is None else min(int(size), int(self.link.tx_len))
        if n <= 0:
            return b""
        data = bytes(self._tx[:n])
        rest = int(self.link.tx_len) - n
        self._tx[0:rest] = self._tx[n : n + rest]
        self.link.tx_len = rest
        if self._serial_faults:
            data = self._apply_serial_faults(data, "tx")
        return data

    def _apply_serial_faults(self, data: bytes, direction: str) -> bytes:
        out = bytearray()
        rng = self._serial_rng
        faults = [f for f in self._serial_faults if f.values["dir"] in (direction, "both")]
        if not faults:
            return data
        for byte in data:
            keep = True
            for f in faults:
                if rng.random() < f.values["rate"]:
                    if f.kind == "serial_drop":
                        keep = False
                    else:
                        byte ^= 1 << rng.randrange(8)
            if keep:
                out.append(byte)
        return bytes(out)

    # ------------------------------------------------------------------ running
    def _schedule(self, tick: int, action, label: str) -> None:
        self._order += 1
        heapq.heappush(self._events, _Event(tick, self._order, action, label))

    def _fire_due(self) -> None:
        while self._events and self._events[0].tick <= self.tick:
            ev = heapq.heappop(self._events)
            ev.action()

    def _run_native(self, ticks: int, stop_byte: int, stop_len: int) -> int:
        link = self.link
        link.stop_byte = stop_byte
        link.stop_len = stop_len
        n_rx = len(self._rx)
        if n_rx and self.state == "running":
            rx_c = (c_uint8 * n_rx).from_buffer(self._rx)
            link.rx_buf = ctypes.addressof(rx_c)
        else:
            rx_c = None
            link.rx_buf = None
            n_rx = 0
        link.rx_len = n_rx
        link.rx_pos = 0
        t0 = time.perf_counter()
        ran = self.plant.run(ticks, self.board, link)
        self.native_wall_s += time.perf_counter() - t0
        consumed = int(link.rx_pos)
        link.rx_buf = None
        link.rx_len = link.rx_pos = 0
        del rx_c
        if consumed:
            del self._rx[:consumed]
        return ran

    def run(self, ticks: int, *, stop_byte: int = -1, stop_len: int = 0) -> int:
        """Advance `ticks` control periods (fewer if a stop condition is met). Returns ticks run."""
        done = 0
        ticks = int(ticks)
        while done < ticks:
            self._fire_due()
            chunk = ticks - done
            if self._events:
                chunk = min(chunk, max(1, self._events[0].tick - self.tick))
            ran = self._run_native(chunk, stop_byte, stop_len)
            done += ran
            if ran < chunk:
                break
        self._fire_due()
        return done

    def advance(self, seconds: float) -> None:
        """Let `seconds` of virtual time pass (at least one period if seconds > 0)."""
        n = self.ticks_for(seconds)
        self.run(n if n or seconds <= 0 else 1)

    def read_until(self, terminator: bytes = b"\n", size: int | None = None, timeout_s: float | None = 1.0) -> bytes:
        """Run virtual time until the host buffer holds `terminator` (or `size` bytes), at most
        timeout_s; return those bytes (everything if the timeout expires)."""
        # a positive timeout waits at least one period: a caller looping until clock() >= end
        # with a float remainder below one period still makes progress
        deadline = (
            NEVER if timeout_s is None else self.tick + (max(1, self.ticks_for(timeout_s)) if timeout_s > 0 else 0)
        )
        term = terminator[-1] if terminator else -1
        while True:
            buf = self._tx[: self.link.tx_len]
            if terminator:
                idx = buf.find(terminator)
                if idx >= 0 and (size is None or idx + len(terminator) <= size):
                    return self.host_read(idx + len(terminator))
            if size is not None and len(buf) >= size:
                return self.host_read(size)
            if self.tick >= deadline:
                return self.host_read(size)
            if self.link.tx_len >= self.link.tx_cap:
                return self.host_read(size)
            self.run(min(deadline - self.tick, 1 << 30), stop_byte=term, stop_len=size or 0)

    def read(self, size: int, timeout_s: float | None = 1.0) -> bytes:
        return self.read_until(b"", size=size, timeout_s=timeout_s)

    def home_at_start(self, timeout_s: float = 180.0) -> None:
        """Home every joint with the firmware's own homing, through the same serial path a
        host uses, before any host connects: a board "homed at power-up" for one-shot CLI
        commands (each `edarm` process opens a new in-process board). Raises SimError when
        homing does not finish."""
        from .client import InProcessHost  # (client imports this module)

        self.host_open()
        try:
            host = InProcessHost(self)
            try:
                host.request("hello")
                host.home(timeout_s=timeout_s)  # waits on `event home` lines, not a status poll
            except SimError as exc:
                text = str(exc)
                if text.startswith("homing did not finish"):
                    raise SimError(f"homing at start did not finish within {timeout_s:g} s ({text})") from None
                raise SimError(f"homing at start failed: {text}") from None
        finally:
            self.host_read()
            self.host_close()

    # ------------------------------------------------------------------ faults
    def inject(self, spec) -> Fault:
        """Inject a fault now (or at its @start if later): a SPEC string or a Fault."""
        [fault] = parse_faults([spec], self.names) if not isinstance(spec, Fault) else [spec]
        self.schedule_fault(fault, relative=True)
        return fault

    def schedule_fault(self, fault: Fault, relative: bool = False) -> None:
        start = self.tick + self.ticks_for(fault.start_s) if relative else self.ticks_for(fault.start_s)
        start = max(start, self.tick)
        self._schedule(start, lambda f=fault: self._activate(f), f"fault {fault}")
        if fault.duration_s is not None:
            self._schedule(
                start + max(1, self.ticks_for(fault.duration_s)), lambda f=fault: self._deactivate(f), f"end {fault}"
            )

    def end_fault(self, fault: Fault) -> None:
        """End one injected fault now (a no-op when it is not active)."""
        self._deactivate(fault)

    def clear_faults(self) -> None:
        for f in list(self.active_faults):
            self._deactivate(f)

    def _jf(self, fault: Fault):
        return self.plant.inputs.joint[self.names.index(fault.joint)]

    def _activate(self, f: Fault) -> None:
        v = f.values
        k = f.kind
        if k == "encoder_stuck":
            self._jf(f).encoder_stuck = 1
        elif k == "encoder_glitch":
            jf = self._jf(f)
            jf.glitch_rate_hz = v["rate"]
            jf.glitch_max_counts = int(v["counts"])
        elif k == "encoder_reversed":
            self._jf(f).encoder_reversed = 1
        elif k == "open_circuit":
            self._jf(f).open_circuit = 1
        elif k == "jam":
            self._jf(f).jammed = 1
        elif k == "torque_step":
            self._jf(f).ext_torque += v["nm"]
        elif k == "torque_sine":
            jf = self._jf(f)
            jf.ext_sine_amp, jf.ext_sine_hz, jf.ext_sine_t0 = v["nm"], v["hz"], self.plant.time
        elif k == "payload":
            self.plant.inputs.payload_kg = v["kg"]
        elif k == "supply_sag":
            self.plant.inputs.supply_v = v["v"]
        elif k in ("serial_corrupt", "serial_drop"):
            self._serial_faults.append(f)
        elif k == "port_close":
            self._link_up = False
            self._rx.clear()
            self.link.tx_len = 0
            self._sync_connected()
        elif k == "estop_button":
            self.plant.inputs.estop_input = 1
        self.active_faults.append(f)
        self._note(f"fault on: {f}")

    def _deactivate(self, f: Fault) -> None:
        if f not in self.active_faults:
            return
        v = f.values
        k = f.kind
        if k == "encoder_stuck":
            self._jf(f).encoder_stuck = 0
        elif k == "encoder_glitch":
            self._jf(f).glitch_rate_hz = 0.0
        elif k == "encoder_reversed":
            self._jf(f).encoder_reversed = 0
        elif k == "open_circuit":
            self._jf(f).open_circuit = 0
        elif k == "jam":
            self._jf(f).jammed = 0
        elif k == "torque_step":
            self._jf(f).ext_torque -= v["nm"]
        elif k == "torque_sine":
            self._jf(f).ext_sine_amp = 0.0
        elif k == "payload":
            self.plant.inputs.payload_kg = self.params.arm["payload_kg"]
        elif k == "supply_sag":
            self.plant.inputs.supply_v = self.plant.nominal_supply_v
        elif k in ("serial_corrupt", "serial_drop"):
            self._serial_faults.remove(f)
        elif k == "port_close":
            self._link_up = True
            self._sync_connected()
        elif k == "estop_button":
            self.plant.inputs.estop_input = 0
        self.active_faults.remove(f)
        self._note(f"fault off: {f}")

    # ------------------------------------------------------------------ visibility (not the protocol)
    def probe(self, joint) -> dict:
        """Firmware internals of one joint (debug/test visibility, edarm_sil_probe)."""
        if not self._sil:
            return {}
        j = self.plant.index(joint)
        buf = (c_float * len(PROBE_FIELDS))()
        n = self._lib.edarm_sil_probe(self._sil, j, buf, len(PROBE_FIELDS))
        return {name: float(buf[i]) for i, name in enumerate(PROBE_FIELDS[: max(n, 0)])}

    # ------------------------------------------------------------------ log
    def open_log(self, path) -> None:
        cols = ["t_s"]
        for name in self.names:
            cols += [f"{name}.{c}" for c in LOG_JOINT_COLUMNS]
        path = pathlib.Path(path)
        partial = path.with_name(path.name + ".partial")  # renamed into place on close
        try:
            self.plant.log_open(str(partial), ",".join(cols) + "\n")
        except OSError:
            raise SimError(f"--log {path}: cannot create the file") from None
        self._log_path = path

    def close_log(self) -> None:
        """Finish the CSV log: flushed, closed, renamed from FILE.partial to FILE."""
        if self._log_path is not None:
            path, self._log_path = self._log_path, None
            self.plant.log_close()
            os.replace(path.with_name(path.name + ".partial"), path)
