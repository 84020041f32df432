"""Find the serial port of an Arduino Due: explicit --port, else EDARM_PORT, else by USB id."""

from __future__ import annotations

import os
from dataclasses import dataclass

from edarm_config.errors import LinkError, UsageError

# boards.txt of the Arduino SAM core: the native USB port and the programming port (16U2).
# Some boards carry the Arduino.org vendor id 2A03 with the same product ids.
DUE_VENDOR_IDS = (0x2341, 0x2A03)
DUE_NATIVE_PID = 0x003E
DUE_PROGRAMMING_PID = 0x003D
# The SAM3X's ROM boot loader (SAM-BA) after the 1200-baud touch on the native port: Atmel's id.
SAMBA_VENDOR_ID = 0x03EB
SAMBA_PRODUCT_ID = 0x6124

ENV_PORT = "EDARM_PORT"


@dataclass(frozen=True)
class PortInfo:
    device: str
    description: str
    vid: int | None
    pid: int | None
    serial_number: str | None
    kind: str  # "due-native", "due-programming", "sam-ba" or "other"
    location: str | None = None  # USB bus path: the same physical socket across re-enumeration

    def as_dict(self) -> dict:
        return {
            "device": self.device,
            "description": self.description,
            "usb_id": None if self.vid is None else f"{self.vid:04x}:{self.pid or 0:04x}",
            "serial_number": self.serial_number,
            "kind": self.kind,
            "location": self.location,
        }


def classify(vid: int | None, pid: int | None) -> str:
    if vid in DUE_VENDOR_IDS:
        if pid == DUE_NATIVE_PID:
            return "due-native"
        if pid == DUE_PROGRAMMING_PID:
            return "due-programming"
    if vid == SAMBA_VENDOR_ID and pid == SAMBA_PRODUCT_ID:
        return "sam-ba"
    return "other"


def list_ports(comports=None) -> list[PortInfo]:
    """Every serial port the OS reports, Dues first (native port before programming port).

    `comports` is injectable for tests (a callable returning pyserial ListPortInfo-like objects).
    """
    if comports is None:
        from serial.tools.list_ports import comports
    found = []
    for p in comports():
        kind = classify(p.vid, p.pid)
        found.append(
            PortInfo(
                p.device,
                p.description or "",
                p.vid,
                p.pid,
                getattr(p, "serial_number", None),
                kind,
                getattr(p, "location", None),
            )
        )
    order = {"due-native": 0, "due-programming": 1, "sam-ba": 2, "other": 3}
    found.sort(key=lambda p: (order[p.kind], p.device))
    return found


def find_due(comports=None) -> str:
    """The device path of the one attached Due; prefers the native USB port.

    The native port is preferred because opening the programming port resets the SAM3X
    (position lost). Raises LinkError with a clear message when there is none, UsageError
    when several Dues make the choice ambiguous.
    """
    dues = [p for p in list_ports(comports) if p.kind in ("due-native", "due-programming")]
    if not dues:
        raise LinkError(
            "no Arduino Due found (USB id 2341:003e/003d or 2a03:...); plug it in, or give "
            f"--port URL or set {ENV_PORT}. Without an arm: --port sim:// (a fresh emulated "
            "board, homed, for one command), or `edarm-sim serve --tcp 127.0.0.1:5555` in another "
            "terminal and --port socket://127.0.0.1:5555 (one emulated board shared by every command)"
        )
    native = [p for p in dues if p.kind == "due-native"]
    candidates = native or dues
    if len(candidates) > 1:
        names = ", ".join(p.device for p in candidates)
        raise UsageError(f"several Arduino Dues found ({names}); choose one with --port")
    if not native:
        # Still usable, but say why the arm may have just lost its position.
        import warnings

        warnings.warn(
            f"{candidates[0].device} is the Due's programming port: opening it resets "
            "the board (use the native USB port)",
            stacklevel=2,
        )
    return candidates[0].device


def resolve_port(port: str | None, comports=None) -> str:
    """--port value, else $EDARM_PORT, else the auto-detected Due."""
    if port:
        return port
    env = os.environ.get(ENV_PORT, "").strip()
    if env:
        return env
    return find_due(comports)


def is_device_path(port: str) -> bool:
    """A device node (/dev/ttyACM0, COM3), as opposed to a pyserial URL (socket://, sim://)."""
    return "://" not in port


def port_kind(port: str, comports=None) -> str:
    """ "due-native", "due-programming", "sam-ba", "other", or "url" for a pyserial URL."""
    if not is_device_path(port):
        return "url"
    real = os.path.realpath(port)
    for p in list_ports(comports):
        if os.path.realpath(p.device) == real:
            return p.kind
    return "other"


def port_holders(device: str, proc_dir: str = "/proc") -> list[str]:
    """Other processes that have `device` open, as "pid N (command line)"; Linux /proc scan,
    empty elsewhere or when nothing can be read."""
    try:
        target = os.stat(device)
    except OSError:
        return []
    me = os.getpid()
    found = []
    try:
        pids = [d for d in os.listdir(proc_dir) if d.isdigit() and int(d) != me]
    except OSError:
        return []
    for pid in pids:
        fd_dir = os.path.join(proc_dir, pid, "fd")
        try:
            fds = os.listdir(fd_dir)
        except OSError:
            continue  # gone, or another user's process
        for fd in fds:
            try:
                st = os.stat(os.path.join(fd_dir, fd))
            except OSError:
                continue
            if st.st_rdev == target.st_rdev and st.st_ino == target.st_ino and st.st_dev == target.st_dev:
                found.append(f"pid {pid} ({_command_line(proc_dir, pid)})")
                break
    return found


def _command_line(proc_dir: str, pid: str) -> str:
    try:
        with open(os.path.join(proc_dir, pid, "cmdline"), "rb") as fh:
            words = [w.decode(errors="replace") for w in fh.read().split(b"\0") if w]
    except OSError:
        return "?"
    text = " ".join([os.path.basename(words[0])] + words[1:]) if words else "?"
    return text if len(text) <= 60 else text[:57] + "..."


def busy_error(device: str, locked: bool = False) -> str | None:
    """The "port busy" message for `device`, or None when no other process holds it."""
    holders = port_holders(device)
    if holders:
        return f"port busy: {device} (held by {', '.join(holders)}); close it there first"
    if locked:
        return f"port busy: {device} is locked by another process"
    return None
