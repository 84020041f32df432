"""`edarm flash`: the image check, bossac's option syntax per version, the port kinds, following
the SAM-BA boot loader's re-enumeration, arduino-cli preferred when installed.

bossac and arduino-cli are fakes (tests/host/fake_tools.py) that parse options as the real
versions do and record their argv; the USB port list is injected."""

import json
import os
import sys
import types

import pytest

from edarm.cli import main
from edarm_config.errors import EXIT_REFUSED, EXIT_USAGE, LinkError, UsageError

sys.path.insert(0, os.path.dirname(__file__))
from fake_tools import cortex_m3_image, fake_arduino_cli, fake_bossac, runs  # noqa: E402

from edarm import flash as flash_mod  # noqa: E402


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


# --------------------------------------------------------------------------- the image


def test_vector_table_check_accepts_a_due_image(tmp_path):
    assert flash_mod.check_image(str(cortex_m3_image(tmp_path / "fw.bin"))) == 4096


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda p: p.write_bytes(b"\x7fELF\x01\x01\x01" + bytes(200)), "ELF"),
        (lambda p: p.write_text(":100000000088002001010800" + "0" * 40 + "\n"), "Intel HEX"),
        (lambda p: cortex_m3_image(p, sp=0x00100000), "stack pointer"),
        (lambda p: cortex_m3_image(p, sp=0x20090000), "stack pointer"),
        (lambda p: cortex_m3_image(p, reset=0x00080100), "Thumb bit"),
        (lambda p: cortex_m3_image(p, reset=0x00000101), "outside the image"),
        (lambda p: cortex_m3_image(p, size=4096, hard=0x00090001), "outside the image"),
        (lambda p: p.write_bytes(b""), "empty"),
        (lambda p: p.write_bytes(b"\x00" * 8), "too short"),
    ],
)
def test_vector_table_check_refuses_what_is_not_a_due_image(tmp_path, make, words):
    image = tmp_path / "fw.bin"
    make(image)
    with pytest.raises(UsageError, match=words):
        flash_mod.check_image(str(image))


def test_bad_image_is_refused_before_the_port_is_touched(capsys, tmp_path, monkeypatch):
    touched = []
    monkeypatch.setattr(flash_mod, "touch", lambda port, open_port=None: touched.append(port))
    image = tmp_path / "fw.bin"
    image.write_bytes(b"\x7fELF" + bytes(100))
    bossac, log = fake_bossac(tmp_path)
    rc, _, err = run(capsys, "--port", "sim://flash-elf", "flash", str(image), "--bossac", str(bossac))
    assert rc == EXIT_USAGE and "ELF" in err
    assert touched == [] and runs(log) == []
    rc, _, err = run(capsys, "--port", "sim://x", "flash", str(tmp_path / "missing.bin"))
    assert rc == EXIT_USAGE and "not found" in err
    hexfile = tmp_path / "fw.hex"
    hexfile.write_text(":00000001FF")
    rc, _, err = run(capsys, "--port", "sim://x", "flash", str(hexfile), "--bossac", "/bin/true")
    assert rc == EXIT_USAGE and ".bin" in err


# --------------------------------------------------------------------------- bossac's syntax


@pytest.mark.parametrize(
    "version, native, expected",
    [
        ("1.6.1-arduino", True, ["-U", "true"]),
        ("1.6.1-arduino", False, ["-U", "false"]),
        ("1.9.1", True, ["-U"]),
        ("1.9.1", False, ["--usb-port=0"]),
    ],
)
def test_bossac_usb_option_per_version(tmp_path, version, native, expected):
    bossac, log = fake_bossac(tmp_path, version)
    text, numbers = flash_mod.bossac_version(str(bossac))
    assert text == version
    image = cortex_m3_image(tmp_path / "fw.bin")
    cmd = flash_mod.bossac_command(str(bossac), "/dev/ttyACM0", str(image), numbers, native_usb=native)
    assert cmd[1] == "--port=ttyACM0"  # bossac 1.6 opens /dev/<name>
    assert cmd[2 : 2 + len(expected)] == expected
    assert flash_mod.run_tool(cmd, out=open(os.devnull, "w")) == 0  # the fake parses it as the real one
    assert runs(log)[-1] == cmd[1:]


def test_the_other_versions_syntax_fails_on_the_fake_as_on_the_real_bossac(tmp_path):
    """The stand-in is strict like the real thing: 1.9 refuses `-U true`, 1.6 refuses bare -U."""
    image = str(cortex_m3_image(tmp_path / "fw.bin"))
    new, _ = fake_bossac(tmp_path, "1.9.1")
    old, _ = fake_bossac(tmp_path, "1.6.1-arduino")
    devnull = open(os.devnull, "w")
    assert (
        flash_mod.run_tool([str(new), "--port=ttyACM0", "-U", "true", "-e", "-w", "-v", "-b", image, "-R"], out=devnull)
        == 1
    )
    assert flash_mod.run_tool([str(old), "--port=ttyACM0", "-U", "-e", "-w", "-v", "-b", image, "-R"], out=devnull) == 1


def test_not_a_bossac_is_refused(tmp_path):
    impostor = tmp_path / "bossac"
    impostor.write_text("#!/bin/sh\necho hello\n")
    impostor.chmod(0o755)
    with pytest.raises(UsageError, match="no version"):
        flash_mod.bossac_version(str(impostor))


# --------------------------------------------------------------------------- USB ports


def port(device, vid, pid, location="1-1.2:1.0", serial=None):
    return types.SimpleNamespace(
        device=device, description="", vid=vid, pid=pid, serial_number=serial, location=location
    )


class UsbBus:
    """The port list over the flash: the Due's native port, SAM-BA after the touch (under
    another ttyACM name), the firmware again after bossac (flag file written by the fake)."""

    def __init__(self, tmp_path, samba_name="/dev/ttyACM1", firmware_name="/dev/ttyACM0", delay_polls=3):
        self.flag = tmp_path / "flashed"
        self.touched = False
        self.polls_since_touch = 0
        self.samba_name = samba_name
        self.firmware_name = firmware_name
        self.delay_polls = delay_polls

    def touch(self, port_name, open_port=None):
        self.touched = True

    def comports(self):
        if self.flag.exists():
            return [port(self.firmware_name, 0x2341, 0x003E)]
        if self.touched:
            self.polls_since_touch += 1
            if self.polls_since_touch <= self.delay_polls:
                return []  # off the bus while it re-enumerates
            return [port(self.samba_name, 0x03EB, 0x6124)]
        return [port("/dev/ttyACM0", 0x2341, 0x003E), port("/dev/ttyUSB0", 0x0403, 0x6001, location="1-3")]


class FakeArm:
    boot_ids = iter(["11111111", "22222222", "33333333"])

    def __init__(self, url, **kw):
        self.url = url

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def info(self):
        return {
            "port": self.url,
            "firmware": "0.1.0",
            "boot_id": next(self.boot_ids),
            "config_hash": "x",
            "reset_cause": "software",
        }


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t

    def sleep(self, s):
        self.t += s


@pytest.fixture
def usb(tmp_path, monkeypatch):
    bus = UsbBus(tmp_path)
    monkeypatch.setattr(flash_mod, "touch", bus.touch)
    monkeypatch.setenv("FAKE_FLASHED_FLAG", str(bus.flag))
    monkeypatch.setenv("PATH", str(tmp_path / "nopath"))  # no arduino-cli unless a test adds one
    FakeArm.boot_ids = iter(["11111111", "22222222"])
    import edarm.arm

    monkeypatch.setattr(edarm.arm, "connect", lambda url, **kw: FakeArm(url))
    return bus


def test_native_port_follows_samba_under_a_new_name(tmp_path, usb):
    bossac, log = fake_bossac(tmp_path, "1.6.1-arduino")
    image = cortex_m3_image(tmp_path / "fw.bin")
    clock = FakeClock()
    messages = []
    result = flash_mod.flash(
        "/dev/ttyACM0",
        str(image),
        bossac=str(bossac),
        comports=usb.comports,
        out=open(os.devnull, "w"),
        log=messages.append,
        sleep=clock.sleep,
        clock=clock,
    )
    assert usb.touched
    assert result["upload_port"] == "/dev/ttyACM1"  # where SAM-BA appeared
    assert runs(log) == [["--port=ttyACM1", "-U", "true", "-e", "-w", "-v", "-b", str(image), "-R"]]
    assert result["before"]["boot_id"] == "11111111" and result["after"]["boot_id"] == "22222222"
    assert result["firmware_port"] == "/dev/ttyACM0"
    assert any("boot loader appeared as /dev/ttyACM1" in m for m in messages)


def test_samba_that_never_appears_is_a_clear_link_error(tmp_path, usb):
    usb.delay_polls = 10**9
    bossac, log = fake_bossac(tmp_path, "1.9.1")
    image = cortex_m3_image(tmp_path / "fw.bin")
    clock = FakeClock()
    with pytest.raises(LinkError, match="03eb:6124"):
        flash_mod.flash(
            "/dev/ttyACM0",
            str(image),
            bossac=str(bossac),
            comports=usb.comports,
            out=open(os.devnull, "w"),
            log=lambda m: None,
            sleep=clock.sleep,
            clock=clock,
        )
    assert runs(log) == []  # bossac never ran


def test_programming_port_uses_rs232_mode_and_says_there_is_no_hello_check(tmp_path, monkeypatch):
    dev = tmp_path / "ttyACM3"
    dev.write_text("")
    monkeypatch.setattr(flash_mod, "touch", lambda p, open_port=None: None)
    monkeypatch.setenv("PATH", str(tmp_path / "nopath"))
    import edarm.arm

    monkeypatch.setattr(edarm.arm, "connect", lambda url, **kw: pytest.fail("no hello on the programming port"))
    bossac, log = fake_bossac(tmp_path, "1.9.1")
    image = cortex_m3_image(tmp_path / "fw.bin")
    messages = []
    result = flash_mod.flash(
        str(dev),
        str(image),
        bossac=str(bossac),
        comports=lambda: [port(str(dev), 0x2341, 0x003D)],
        out=open(os.devnull, "w"),
        log=messages.append,
    )
    assert runs(log)[0][1] == "--usb-port=0"
    assert result["after"] is None and "no hello check" in result["note"]
    assert any("programming port" in m and "no hello" in m for m in messages)


def test_arduino_cli_is_preferred_when_installed(tmp_path, usb, monkeypatch):
    cli, cli_log = fake_arduino_cli(tmp_path / "bin")
    bossac, bossac_log = fake_bossac(tmp_path, "1.9.1")
    monkeypatch.setenv("PATH", str(tmp_path / "bin"))
    image = cortex_m3_image(tmp_path / "fw.bin")
    result = flash_mod.flash(
        "/dev/ttyACM0",
        str(image),
        bossac=str(bossac),
        comports=usb.comports,
        out=open(os.devnull, "w"),
        log=lambda m: None,
    )
    assert result["uploader"] == "arduino-cli"
    assert runs(cli_log) == [
        [
            "upload",
            "--fqbn",
            "arduino:sam:arduino_due_x",
            "--port",
            "/dev/ttyACM0",
            "--input-file",
            str(image),
            "--verify",
        ]
    ]
    assert runs(bossac_log) == [] and not usb.touched  # arduino-cli touches the port itself
    # --uploader bossac overrides the preference
    usb.flag.unlink()
    FakeArm.boot_ids = iter(["44444444", "55555555"])
    result = flash_mod.flash(
        "/dev/ttyACM0",
        str(image),
        bossac=str(bossac),
        uploader="bossac",
        comports=usb.comports,
        out=open(os.devnull, "w"),
        log=lambda m: None,
        sleep=FakeClock().sleep,
    )
    assert result["uploader"] == "bossac" and runs(bossac_log)


# --------------------------------------------------------------------------- end to end on sim://


def test_flash_end_to_end_on_the_emulator(capsys, tmp_path, monkeypatch):
    pytest.importorskip("hil_sim.protocol_sim", reason="the emulator (hil_sim) is needed: make venv && make sil")
    from hil_sim import protocol_sim

    monkeypatch.setenv("PATH", str(tmp_path / "nopath") + os.pathsep + os.environ.get("PATH", ""))
    image = cortex_m3_image(tmp_path / "edarm_due.bin", size=1234)
    bossac, log = fake_bossac(tmp_path, "1.9.1")
    url = "sim://host-flash"
    rc, out, _ = run(capsys, "--port", url, "info", "--json")
    boot_before = json.loads(out)["boot_id"]
    rc, out, err = run(capsys, "--port", url, "flash", str(image), "--bossac", str(bossac), "--json")
    assert rc == 0, err
    result = json.loads(out)
    assert result["before"]["boot_id"] == boot_before
    assert result["after"]["boot_id"] != boot_before
    assert result["after"]["reset_cause"] == "software"
    assert runs(log) == [[f"--port={url}", "-U", "-e", "-w", "-v", "-b", str(image), "-R"]]
    assert "Verify successful" in err and "Write 1234 bytes" in err  # bossac's output, on stderr under --json
    protocol_sim.discard("host-flash")


def test_flash_failure_of_bossac_exits_1(capsys, tmp_path, monkeypatch):
    pytest.importorskip("hil_sim.protocol_sim", reason="the emulator (hil_sim) is needed")
    image = cortex_m3_image(tmp_path / "fw.bin")
    bossac, _ = fake_bossac(tmp_path)
    monkeypatch.setenv("FAKE_BOSSAC_RC", "3")
    rc, _, err = run(capsys, "--port", "sim://host-flash-fail", "flash", str(image), "--bossac", str(bossac))
    assert rc == EXIT_REFUSED and "exit code 3" in err
