"""Flash new firmware onto the Due: check the image, 1200-baud touch, follow the boot loader's
port, bossac (or arduino-cli), check the new firmware's hello.

What the real parts do (and the fakes in tests/host/test_host_flash.py imitate):

* The image is a raw binary linked at the SAM3X's flash (0x80000, 512 KiB). Its first words
  are the Cortex-M3 vector table: the initial stack pointer (inside SRAM, 0x20000000 up to
  0x20088000, the top of SRAM1) and the reset, NMI and HardFault handlers (addresses in
  flash with the Thumb bit set). An ELF or Intel-HEX file renamed .bin fails this check
  before the port is touched.
* Native USB port (2341:003e): opening it at 1200 baud and closing it makes the SAM3X erase
  its flash and reset into the ROM boot loader, SAM-BA, which enumerates as 03eb:6124 -
  possibly under another ttyACM name. Like the Arduino SAM core (`wait_for_upload_port`),
  the upload port is the boot loader's port as it reappears, found in the port list.
* Programming port (2341:003d, the 16U2 bridge): the same touch makes the 16U2 erase and
  reset the SAM3X; the port keeps its name (`wait_for_upload_port=false`). bossac must be
  told it is not USB (`native_usb=false`). The edarm firmware talks on the native port only,
  so after flashing through the programming port there is no hello to check: that is said.
* bossac's option syntax differs by version (`bossac --help` prints "... Version X"):
  1.6.1-arduino (the one arduino-cli and PlatformIO bundle for the Due) takes
  `-U true|false` (a required boolean, arduino:sam's `-U {upload.native_usb}`); 1.7 and
  later (Debian's bossa-cli 1.9.1) make the value optional and numeric: bare `-U` for USB,
  `--usb-port=0` for a UART, and `-U true` is refused as an extra argument. bossac opens
  `/dev/<name>` from `--port=<name>` (1.6 prepends /dev/), so it gets the device's name.
* arduino-cli, when installed with the arduino:sam core, does the touch, the port following
  and bossac itself: `arduino-cli upload --fqbn arduino:sam:arduino_due_x[_dbg] --port P
  --input-file FILE.bin`. It is preferred (`--uploader auto`).
"""

from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
import sys
import time

from edarm_config.errors import BoardRefused, LinkError, UsageError

from .ports import is_device_path, list_ports, port_kind

TOUCH_BAUD = 1200
REENUMERATE_TIMEOUT_S = 10.0  # a Due's boot loader appears within ~1-3 s of the touch
RECONNECT_TIMEOUT_S = 15.0  # bossac -R, then the new firmware boots and says hello
BOSSAC_TIMEOUT_S = 120.0
PORT_POLL_S = 0.1

# SAM3X8E memory map (datasheet: internal flash at 0x80000, 512 KiB; SRAM0 64 KiB at
# 0x20000000, SRAM1 32 KiB at 0x20080000, so the highest stack top is 0x20088000).
FLASH_START = 0x00080000
FLASH_SIZE = 512 * 1024
SRAM_START = 0x20000000
SRAM_END = 0x20088000
VECTOR_NAMES = ("reset", "NMI", "HardFault")

FQBN_NATIVE = "arduino:sam:arduino_due_x"
FQBN_PROGRAMMING = "arduino:sam:arduino_due_x_dbg"


# --------------------------------------------------------------------------- the image


def check_image(image: str) -> int:
    """UsageError unless `image` is a raw Cortex-M3 binary for the SAM3X's flash; returns
    its size. Runs before anything touches the port."""
    if not os.path.isfile(image):
        raise UsageError(f"firmware image not found: {image}")
    if not image.lower().endswith(".bin"):
        raise UsageError(f"firmware image must be a raw .bin (bossac -w), got: {image}")
    size = os.path.getsize(image)
    if size == 0:
        raise UsageError(f"firmware image is empty: {image}")
    with open(image, "rb") as fh:
        head = fh.read(16)
    if head.startswith(b"\x7fELF"):
        raise UsageError(
            f"{image} is an ELF file, not a raw binary: convert it with "
            "`arm-none-eabi-objcopy -O binary FILE.elf FILE.bin`"
        )
    if head[:1] == b":" and all(chr(c) in "0123456789ABCDEFabcdef:\r\n" for c in head):
        raise UsageError(
            f"{image} is an Intel HEX file, not a raw binary: convert it with "
            "`arm-none-eabi-objcopy -I ihex -O binary FILE.hex FILE.bin`"
        )
    if size < 16:
        raise UsageError(f"{image} is {size} bytes: too short for a Cortex-M3 vector table")
    if size > FLASH_SIZE:
        raise UsageError(f"{image} is {size} bytes, larger than the SAM3X's {FLASH_SIZE} bytes of flash")
    sp, *handlers = struct.unpack("<4I", head)
    if not (SRAM_START <= sp <= SRAM_END and sp % 4 == 0):
        raise UsageError(
            f"{image}: initial stack pointer 0x{sp:08x} is not in the SAM3X's SRAM "
            f"(0x{SRAM_START:08x}..0x{SRAM_END:08x}): not a Due firmware image"
        )
    for name, addr in zip(VECTOR_NAMES, handlers):
        if not addr & 1:
            raise UsageError(f"{image}: {name} vector 0x{addr:08x} lacks the Thumb bit: not a Cortex-M image")
        if not FLASH_START <= (addr & ~1) < FLASH_START + size:
            raise UsageError(
                f"{image}: {name} vector 0x{addr:08x} points outside the image in flash "
                f"(0x{FLASH_START:08x}..0x{FLASH_START + size:08x}): linked for another address?"
            )
    return size


# --------------------------------------------------------------------------- bossac


def find_tool(name: str, hint: str) -> str:
    path = shutil.which(name) if os.sep not in name else (name if os.access(name, os.X_OK) else None)
    if not path:
        raise UsageError(f"{name} not found: {hint}")
    return path


def find_bossac(bossac: str | None) -> str:
    return find_tool(bossac or "bossac", "install the bossa-cli package or give --bossac PATH")


def bossac_version(bossac: str, run=subprocess.run) -> tuple[str, tuple[int, ...]]:
    """("1.9.1", (1, 9, 1)) from `bossac --help` (which exits 1 after printing it)."""
    try:
        proc = run([bossac, "--help"], capture_output=True, text=True, timeout=10, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise UsageError(f"cannot run {bossac} --help: {exc}") from exc
    text = (proc.stdout or "") + (proc.stderr or "")
    m = re.search(r"Version\s+(\d+)\.(\d+)(?:\.(\d+))?(\S*)", text)
    if not m:
        raise UsageError(f"{bossac} --help printed no version: is it bossac? ({text.strip()[:80]!r})")
    numbers = tuple(int(g) for g in m.groups()[:3] if g is not None)
    return ".".join(str(n) for n in numbers) + m.group(4), numbers


def bossac_port_name(port: str) -> str:
    """What bossac's --port wants: the device's name under /dev (1.6 opens /dev/<name>)."""
    if not is_device_path(port):
        return port
    real = os.path.realpath(port)
    if os.path.dirname(real) == "/dev":
        return os.path.basename(real)
    return real


def bossac_command(bossac: str, port: str, image: str, version: tuple[int, ...], native_usb: bool = True) -> list[str]:
    """The argv for bossac `version` writing `image` through `port`."""
    if version < (1, 7):
        usb = ["-U", "true" if native_usb else "false"]  # 1.6.x: required boolean value
    else:
        usb = ["-U"] if native_usb else ["--usb-port=0"]  # 1.7+: optional numeric value
    return [bossac, f"--port={bossac_port_name(port)}", *usb, "-e", "-w", "-v", "-b", image, "-R"]


def run_tool(cmd: list[str], out=None, timeout: float = BOSSAC_TIMEOUT_S) -> int:
    """Run an uploader, copying its output live (users need it: bossac has Due quirks)."""
    out = out or sys.stdout
    try:
        proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True, bufsize=1
        )
    except OSError as exc:
        raise UsageError(f"cannot run {cmd[0]}: {exc}") from exc
    assert proc.stdout is not None
    try:
        for line in proc.stdout:
            out.write(line)
            out.flush()
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise LinkError(f"{os.path.basename(cmd[0])} did not finish within {timeout:g} s") from None
    except BaseException:  # Ctrl-C / SIGTERM: do not leave the uploader running
        proc.kill()
        proc.wait()
        raise


run_bossac = run_tool


# --------------------------------------------------------------------------- arduino-cli


def arduino_cli_ready(arduino_cli: str | None = None, run=subprocess.run) -> str | None:
    """arduino-cli's path when it is installed with the arduino:sam core, else None."""
    path = arduino_cli or shutil.which("arduino-cli")
    if not path:
        return None
    try:
        proc = run([path, "core", "list"], capture_output=True, text=True, timeout=30, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return path if proc.returncode == 0 and "arduino:sam" in proc.stdout else None


def arduino_cli_command(arduino_cli: str, port: str, image: str, native_usb: bool) -> list[str]:
    fqbn = FQBN_NATIVE if native_usb else FQBN_PROGRAMMING
    return [arduino_cli, "upload", "--fqbn", fqbn, "--port", port, "--input-file", image, "--verify"]


# --------------------------------------------------------------------------- the port


def touch(port: str, open_port=None) -> None:
    """Open at 1200 baud and close again: the Due's 'erase and reset into boot loader' signal."""
    if open_port is None:
        from .link import open_serial as open_port
    try:
        ser = open_port(port, baudrate=TOUCH_BAUD)
        ser.close()
    except OSError as exc:  # serial.SerialException is an OSError
        raise LinkError(f"1200-baud touch on {port} failed: {exc}") from exc


def wait_for_upload_port(
    port: str, kind: str, comports=None, timeout: float = REENUMERATE_TIMEOUT_S, sleep=time.sleep, clock=time.monotonic
) -> str:
    """The port to upload through after the touch.

    Native port: the board drops off USB and SAM-BA (03eb:6124) enumerates, maybe under a
    new name. Wait for a SAM-BA port - the one at the same USB location as the touched
    port if known, else one that was not there before. Programming port: it stays (the
    16U2 does not re-enumerate), so it is the upload port once it exists; so is a port of
    unknown kind (no USB ids: a pty, an adapter). URL ports (sim://, socket://) have no
    port list: the same URL."""
    if not is_device_path(port):
        return port
    listing = lambda: list_ports(comports)
    before = listing()
    origin = next((p for p in before if os.path.realpath(p.device) == os.path.realpath(port)), None)
    before_devices = {p.device for p in before}
    deadline = clock() + timeout
    if kind != "due-native":
        while not os.path.exists(port):
            if clock() >= deadline:
                raise LinkError(f"{port} did not come back within {timeout:g} s after the 1200-baud touch")
            sleep(PORT_POLL_S)
        return port
    while True:
        now_ports = listing()
        samba = [p for p in now_ports if p.kind == "sam-ba"]
        same_place = [p for p in samba if origin is not None and origin.location and p.location == origin.location]
        new = [p for p in samba if p.device not in before_devices or p.device == port]
        choice = same_place or new or []
        if len(choice) == 1 or (choice and same_place):
            return choice[0].device
        if len(new) > 1:
            raise LinkError(
                "several SAM-BA boot loaders appeared after the touch ("
                + ", ".join(p.device for p in new)
                + "): unplug the other boards"
            )
        if clock() >= deadline:
            raise LinkError(
                f"no SAM-BA boot loader (USB 03eb:6124) appeared within {timeout:g} s after the "
                f"1200-baud touch on {port}: press the Due's ERASE button for a second, then RESET, "
                "and flash again"
            )
        sleep(PORT_POLL_S)


def find_firmware_port(
    port: str, comports=None, timeout: float = RECONNECT_TIMEOUT_S, sleep=time.sleep, clock=time.monotonic
) -> str:
    """After bossac -R the new firmware enumerates as the native port again, maybe under a
    new name: the original name if it is a Due native port again, else the only one."""
    if not is_device_path(port):
        return port
    deadline = clock() + timeout
    while True:
        native = [p for p in list_ports(comports) if p.kind == "due-native"]
        if any(p.device == port for p in native):
            return port
        if len(native) == 1:
            return native[0].device
        if clock() >= deadline:
            if len(native) > 1:
                raise LinkError(
                    "several Due native ports after flashing ("
                    + ", ".join(p.device for p in native)
                    + "): check the new firmware with `edarm --port PORT info`"
                )
            raise LinkError(f"the Due's native port did not come back within {timeout:g} s after flashing")
        sleep(PORT_POLL_S)


# --------------------------------------------------------------------------- the sequence


def flash(
    port: str,
    image: str,
    *,
    bossac: str | None = None,
    uploader: str = "auto",
    config=None,
    force: bool = False,
    out=None,
    log=None,
    comports=None,
    arduino_cli: str | None = None,
    sleep=time.sleep,
    clock=time.monotonic,
) -> dict:
    """The whole sequence. Returns {"before", "after" (hello dicts or None), "uploader",
    "command", "upload_port", "port_kind", "note"}. `out` receives the uploader's output,
    `log` one-line progress messages (default stderr)."""
    from .arm import connect

    out = out or sys.stdout
    log = log or (lambda msg: print(f"edarm: {msg}", file=sys.stderr))
    size = check_image(image)
    kind = port_kind(port, comports)
    if kind == "sam-ba":
        native_usb = True  # already in the boot loader (an earlier flash stopped half way)
    else:
        native_usb = kind != "due-programming"
    if uploader not in ("auto", "arduino-cli", "bossac"):
        raise UsageError(f"uploader must be auto, arduino-cli or bossac (got {uploader!r})")
    cli = None
    if uploader in ("auto", "arduino-cli") and is_device_path(port) and kind != "sam-ba":
        cli = arduino_cli_ready(arduino_cli)
        if uploader == "arduino-cli" and cli is None:
            raise UsageError(
                "arduino-cli with the arduino:sam core not found: `arduino-cli core install "
                "arduino:sam`, or --uploader bossac"
            )
    if cli is None:
        bossac_path = find_bossac(bossac)
        version_text, version = bossac_version(bossac_path)
        log(f"{bossac_path}: bossac {version_text} (image {size} bytes, vector table ok)")

    before = None
    if kind == "due-programming":
        log(
            f"{port} is the Due's programming port: the edarm firmware talks on the native port, "
            "so no hello can be checked before or after flashing here"
        )
    elif kind != "sam-ba":
        try:
            with connect(port, config=config, force=True, timeout=2.0) as arm:
                before = arm.info()
            log(f"board says hello: firmware {before.get('firmware')} boot id {before.get('boot_id')}")
        except LinkError as exc:
            if str(exc).startswith("port busy"):
                raise
            # A board with broken firmware (or already in its boot loader) must still be flashable.
            log(f"no hello before flashing ({exc}); flashing anyway")

    if cli is not None:
        cmd = arduino_cli_command(cli, port, image, native_usb)
        upload_port = port
        log("running " + " ".join(cmd) + "  (it does the 1200-baud touch and finds the boot loader)")
        rc = run_tool(cmd, out=out)
        tool = "arduino-cli"
    else:
        if kind != "sam-ba":
            log(f"1200-baud touch on {port}: reset into the boot loader")
            touch(port)
            upload_port = wait_for_upload_port(port, kind, comports, sleep=sleep, clock=clock)
            if upload_port != port:
                log(f"boot loader appeared as {upload_port}")
        else:
            upload_port = port
        cmd = bossac_command(bossac_path, upload_port, image, version, native_usb)
        log("running " + " ".join(cmd))
        rc = run_tool(cmd, out=out)
        tool = "bossac"
    if rc != 0:
        raise BoardRefused(f"{tool} failed with exit code {rc}; the board stays in its boot loader (run flash again)")
    result = {
        "before": before,
        "after": None,
        "uploader": tool,
        "command": cmd,
        "upload_port": upload_port,
        "port_kind": kind,
        "note": None,
    }
    if kind == "due-programming":
        result["note"] = (
            "no hello check: the firmware's link is the native USB port; plug it in and run `edarm info` there"
        )
        log(result["note"])
        return result

    firmware_port = (
        find_firmware_port(port, comports, sleep=sleep, clock=clock) if kind in ("due-native", "sam-ba") else port
    )
    log(f"reconnecting to the new firmware on {firmware_port}")
    after = _reconnect_hello(firmware_port, config=config, force=force)
    if before is not None and after.get("boot_id") == before.get("boot_id"):
        raise BoardRefused(f"the board did not restart after flashing (boot id {after.get('boot_id')} unchanged)")
    log(f"new firmware says hello: firmware {after.get('firmware')} boot id {after.get('boot_id')}")
    result["after"] = after
    result["firmware_port"] = firmware_port
    return result


def _reconnect_hello(port, *, config, force, timeout: float = RECONNECT_TIMEOUT_S) -> dict:
    from .arm import connect

    # connect() itself retries hello for `timeout` (in the port's own clock: the emulator's
    # boot-loader dwell passes in virtual time).
    with connect(port, config=config, force=force, timeout=timeout) as arm:
        return arm.info()
