"""The firmware builds the issue asks for: host -Werror check, Cortex-M3 size and symbol
check, the Due glue against the stand-in Arduino API, and consistency of what the builds
assume (firmware version, the Arduino unity file, rebuild on header change)."""

from __future__ import annotations

import re
import subprocess

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

ARM_PACKAGES = "gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib"


def test_firmware_core_compiles_warning_free_on_host(fw):
    proc = fw.make_ok("check")
    assert "warning:" not in proc.stderr


def test_firmware_arm_build_size_and_forbidden_symbols(fw):
    fw.require_tool("arm-none-eabi-g++", ARM_PACKAGES)
    proc = fw.make_ok("arm")
    m = re.search(r"arm: flash (\d+) bytes .* RAM (\d+) bytes", proc.stdout)
    assert m, proc.stdout
    flash, ram = int(m.group(1)), int(m.group(2))
    assert 0 < flash < 512 * 1024 and 0 < ram < 96 * 1024
    assert "arm: no malloc / operator new / __aeabi_d*" in proc.stdout


def test_firmware_symbol_check_catches_double_arithmetic(fw, tmp_path):
    """The forbidden-symbol check is not vacuous: a double multiply is refused."""
    fw.require_tool("arm-none-eabi-g++", ARM_PACKAGES)
    src = tmp_path / "uses_double.cpp"
    src.write_text('volatile double a = 1.5, b = 2.5;\nextern "C" void f() { a = a * b; }\n')
    obj = tmp_path / "uses_double.o"
    subprocess.run(
        ["arm-none-eabi-g++", "-std=gnu++11", "-Os", "-mcpu=cortex-m3", "-mthumb", "-c", str(src), "-o", str(obj)],
        check=True,
    )
    proc = fw.make("symcheck", f"ELF={obj}")
    assert proc.returncode != 0
    assert "__aeabi_dmul" in proc.stdout


def test_firmware_glue_compiles_against_arduino_stub_host(fw):
    fw.make_ok("glue-host")


def test_firmware_glue_compiles_against_arduino_stub_arm(fw):
    fw.require_tool("arm-none-eabi-g++", ARM_PACKAGES)
    fw.make_ok("glue-arm")


def test_firmware_version_matches_project_version(fw):
    header = (fw.firmware / "core" / "firmware_version.h").read_text()
    version = re.search(r'#define EDARM_FIRMWARE_VERSION "([^"]+)"', header).group(1)
    project = tomllib.loads((fw.repo / "pyproject.toml").read_text())["project"]["version"]
    assert version == project


def test_firmware_core_is_an_arduino_library_of_the_same_version(fw):
    """arduino-cli (--library firmware/core) and PlatformIO (lib_deps = symlink://core) build
    the core in place as a flat-layout library; its version is the firmware version."""
    props = dict(
        line.split("=", 1)
        for line in (fw.firmware / "core" / "library.properties").read_text().splitlines()
        if "=" in line
    )
    header = (fw.firmware / "core" / "firmware_version.h").read_text()
    assert props["version"] == re.search(r'EDARM_FIRMWARE_VERSION "([^"]+)"', header).group(1)
    assert props["architectures"] == "sam"
    assert not (fw.firmware / "core" / "src").exists()  # flat layout: root sources compiled
    assert (fw.firmware / "core" / props["includes"]).exists()
    ini = (fw.firmware / "platformio.ini").read_text()
    assert "symlink://core" in ini and "board = dueUSB" in ini and "board = due\n" in ini


def test_firmware_sil_rebuilds_when_core_or_gains_change(fw):
    fw.make_ok("sil")
    assert fw.make("-q", "sil").returncode == 0  # up to date now
    # -W pretends a file was just modified (nothing on disk is touched).
    for changed in ("core/lspb.h", "core/generated/edarm_gains.h", "core/board.cpp"):
        dry = fw.make("-n", "-W", changed, "sil")
        assert dry.returncode == 0, dry.stderr
        assert "libedarm_sil.so" in dry.stdout, f"{changed} does not trigger a SIL rebuild"


def test_firmware_full_image_link_size_and_forbidden_symbols(fw):
    """Glue + core + the stand-in SAM core startup/libsam + newlib-nano, linked for the SAM3X8E:
    within 64 KB flash / 16 KB static RAM, and no heap, stdio, exceptions or double helpers."""
    fw.require_tool("arm-none-eabi-g++", ARM_PACKAGES)
    proc = fw.make_ok("image")
    m = re.search(r"image: flash (\d+) bytes .* RAM (\d+) bytes", proc.stdout)
    assert m, proc.stdout
    flash, ram = int(m.group(1)), int(m.group(2))
    assert 16 * 1024 < flash <= 64 * 1024 and 4 * 1024 < ram <= 16 * 1024
    assert "image: no heap / stdio / exceptions / __aeabi_d*" in proc.stdout
    nm = subprocess.run(
        ["arm-none-eabi-nm", str(fw.firmware / "build" / "image" / "edarm_due.elf")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    for must in (
        "Reset_Handler",
        "HardFault_Handler",
        "sysTickHook",
        "_ZN5edarm5Board11controlTickERKNS_11BoardInputsERNS_12BoardOutputsE",
        "_ZN5edarm5Board11serviceHostEb",
    ):
        assert must in nm  # a whole image: startup, the glue's fault handler, the control tick, the host link


def test_image_symbol_check_catches_stdio_and_the_heap(fw, tmp_path):
    fw.require_tool("arm-none-eabi-g++", ARM_PACKAGES)
    src = tmp_path / "uses_printf.cpp"
    src.write_text(
        '#include <stdio.h>\n#include <stdlib.h>\nvoid *g_keep;\nextern "C" void f(int x) { printf("%d", x); g_keep = malloc(4); }\n'
    )
    obj = tmp_path / "uses_printf.o"
    subprocess.run(
        ["arm-none-eabi-g++", "-std=gnu++11", "-Os", "-mcpu=cortex-m3", "-mthumb", "-c", str(src), "-o", str(obj)],
        check=True,
    )
    proc = fw.make("image-symcheck", f"ELF={obj}")
    assert proc.returncode != 0
    assert "printf" in proc.stdout and "malloc" in proc.stdout


def test_due_target_explains_how_to_install_arduino_cli(fw):
    proc = fw.make("due", "ARDUINO_CLI=/nonexistent/arduino-cli")
    assert proc.returncode != 0
    assert "arduino-cli not found" in proc.stderr and "arduino:sam@1.6.12" in proc.stderr


def test_build_paths_pin_the_arduino_sam_core():
    import pathlib

    fwdir = pathlib.Path(__file__).resolve().parents[2] / "firmware"
    sketch = (fwdir / "edarm_due" / "sketch.yaml").read_text()
    assert "fqbn: arduino:sam:arduino_due_x" in sketch and "platform: arduino:sam (1.6.12)" in sketch
    ini = (fwdir / "platformio.ini").read_text()
    assert re.search(r"^platform = atmelsam@\d+\.\d+\.\d+$", ini, re.M)
    assert "framework-arduino-sam@~1.10612" in ini
    assert ".pio/" in (fwdir.parent / ".gitignore").read_text().split()
