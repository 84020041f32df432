"""The emulator's native builds: the firmware SIL library is optimised the same way from the
checkout (firmware/Makefile SIL_OPT) and from a wheel (hil_sim/native_build.py, which cannot
read the Makefile there), and neither build is tied to the build machine's CPU."""

import re

from hil_sim import native_build


def _makefile_sil_opt() -> list[str]:
    text = (native_build.REPO_ROOT / "firmware" / "Makefile").read_text()
    m = re.search(r"^SIL_OPT\s*:=\s*(.+)$", text, re.M)
    assert m, "firmware/Makefile has no SIL_OPT line"
    return m.group(1).split()


def test_sim_wheel_sil_build_uses_the_makefile_optimisation():
    wheel = [*native_build.SIL_CXXFLAGS, *native_build.SIL_LTO]
    missing = [flag for flag in _makefile_sil_opt() if flag not in wheel]
    assert not missing, f"the wheel's SIL build lacks the Makefile's {missing}"


def test_sim_native_builds_are_portable():
    flags = [*_makefile_sil_opt(), *native_build.SIL_CXXFLAGS, *native_build.SIL_LTO, *native_build.CFLAGS]
    tied = [f for f in flags if f.startswith(("-march", "-mtune=native", "-mcpu")) or "fast-math" in f]
    assert not tied, f"machine-specific or value-changing flags in the emulator's builds: {tied}"
