"""The Due glue may use only what the real Arduino SAM core 1.6.12 provides.

firmware/tests/arduino_stub/core_api.txt lists every core name the glue uses, with the real
header (or source) that declares it; the stand-in Arduino.h declares exactly those (and a
few the models need). This test extracts the names the stand-in declares, intersects them
with the identifiers in the glue's code (comments stripped), and fails when the glue uses a
stand-in name that the list does not attribute to the real core, or uses a name the real
core is known to lack (DWT in CMSIS V2.11) or that the glue must avoid (libsam PWMC_*,
availableForWrite as a TX guard)."""

from __future__ import annotations

import pathlib
import re

FW = pathlib.Path(__file__).resolve().parents[2] / "firmware"
STUB = FW / "tests" / "arduino_stub" / "Arduino.h"
API = FW / "tests" / "arduino_stub" / "core_api.txt"
GLUE = (
    sorted((FW / "edarm_due").glob("*.cpp"))
    + sorted((FW / "edarm_due").glob("*.h"))
    + [FW / "edarm_due" / "edarm_due.ino"]
)

IDENT = re.compile(r"\b[A-Za-z_][A-Za-z0-9_]*\b")


def strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r"//[^\n]*", " ", text)
    return re.sub(r'"(?:\\.|[^"\\])*"', '""', text)


def stub_declared_names() -> set[str]:
    text = strip_comments(STUB.read_text())
    names = set(re.findall(r"#define\s+([A-Za-z_]\w*)", text))
    names |= set(re.findall(r"\}\s*([A-Za-z_]\w*)\s*;", text))  # typedef struct {...} Name;
    names |= set(re.findall(r"typedef\s+[\w\s\*]+?\b([A-Za-z_]\w*)\s*;", text))
    names |= set(re.findall(r"\b(?:class|struct|enum)\s+([A-Za-z_]\w*)", text))
    for body in re.findall(r"enum\s*\w*\s*\{([^}]*)\}", text):  # enumerators
        names |= set(re.findall(r"([A-Za-z_]\w*)\s*(?:=|,|$)", body))
    names |= set(
        re.findall(
            r"\b(?:RwReg|RoReg|WoReg|PwmCh_num|TcChannel|uint8_t|uint32_t|EPioType|EAnalogChannel|EPWMChannel|ETCChannel)\s+([A-Za-z_]\w*)\s*(?:\[|;|,)",
            text,
        )
    )
    names |= set(re.findall(r"\bPio\s*\*\s*([A-Za-z_]\w*)\s*;", text))
    names |= set(re.findall(r"\b([A-Za-z_]\w*)\s*\(", text))  # functions and methods
    names |= set(re.findall(r"extern\s+[\w\s]+?\b([A-Za-z_]\w*)\s*(?:\[\])?\s*;", text))
    # C++ words, and parameter / StubReg internals that are not core API
    return names - {
        "if",
        "return",
        "sizeof",
        "operator",
        "defined",
        "extern",
        "uint32_t",
        "uint8_t",
        "int32_t",
        "bool",
        "void",
        "volatile",
        "pin",
        "raw",
    }


def glue_identifiers() -> set[str]:
    out: set[str] = set()
    for f in GLUE:
        out |= set(IDENT.findall(strip_comments(f.read_text())))
    return out


def api_list() -> tuple[dict[str, str], dict[str, str]]:
    allowed, banned = {}, {}
    for line in API.read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        name, _, where = line.partition(" ")
        (banned if name.startswith("!") else allowed)[name.lstrip("!")] = where.strip()
    return allowed, banned


def test_every_core_name_the_glue_uses_is_attributed_to_the_real_core():
    allowed, _ = api_list()
    used = glue_identifiers() & stub_declared_names()
    used.discard("EDARM_CORE_REGISTER")  # the glue's own by-address macro (the stand-in's test seam)
    missing = sorted(used - set(allowed))
    assert not missing, f"glue uses stand-in names not listed (with their real header) in {API.name}: {missing}"
    assert len(used) > 60, sorted(used)  # the extraction works: the glue uses many core names


def test_the_list_names_only_what_the_stand_in_declares():
    allowed, banned = api_list()
    declared = stub_declared_names()
    unknown = sorted(n for n in allowed if n not in declared)
    assert not unknown, f"{API.name} lists names the stand-in does not declare: {unknown}"
    for name, where in allowed.items():
        assert where, f"{name}: no source header given"


def test_the_glue_avoids_what_the_real_core_lacks_or_gets_wrong():
    _, banned = api_list()
    assert {"DWT", "DWT_Type", "DWT_CTRL_CYCCNTENA_Msk", "PWMC_ConfigureChannel", "availableForWrite"} <= set(banned)
    used = glue_identifiers() & set(banned)
    assert not used, f"glue uses {sorted(used)}: " + "; ".join(f"{n}: {banned[n]}" for n in sorted(used))
    # The stand-in itself must not offer the names the real CMSIS lacks.
    declared = stub_declared_names()
    assert not {"DWT", "DWT_Type", "DWT_CTRL_CYCCNTENA_Msk"} & declared


def test_the_check_is_not_vacuous(tmp_path):
    """A glue file using DWT or PWMC_SetDutyCycle is caught by the same extraction."""
    _, banned = api_list()
    bad = "void f() { DWT->CTRL |= DWT_CTRL_CYCCNTENA_Msk; PWMC_SetDutyCycle(PWM, 0, 0); }\n"
    assert {"DWT", "DWT_CTRL_CYCCNTENA_Msk", "PWMC_SetDutyCycle"} <= set(IDENT.findall(strip_comments(bad))) & set(
        banned
    )
