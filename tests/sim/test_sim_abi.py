"""The one binding of the native ABIs (hil_sim.sil_abi): every mirrored struct is checked
field by field against the layout tables the C libraries export, and nothing else in the
repository declares its own copy."""

import ctypes
import pathlib
import re

import pytest

from hil_sim import sil_abi

REPO = pathlib.Path(__file__).resolve().parents[2]


def test_sim_abi_layouts_match_field_by_field():
    sil = sil_abi.load_sil()
    plant = sil_abi.load_plant()
    for fn, structs in ((sil.edarm_sil_layout, sil_abi.SIL_STRUCTS), (plant.plant_layout, sil_abi.PLANT_STRUCTS)):
        sil_abi.check_layout(fn, structs, "test")  # raises on any difference
        for which, (cname, cls) in structs.items():
            c_fields = sil_abi._c_layout(fn, which)
            assert c_fields, cname
            if cls is not sil_abi.PlantMembers:
                assert len(c_fields) == len(cls._fields_), cname


def _variant(cls, mutate):
    fields = mutate(list(cls._fields_))
    return type(cls.__name__, (ctypes.Structure,), {"_fields_": fields})


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda f: f[:1] + [f[2], f[1]] + f[3:], "fields differ"),  # two fields swapped
        (lambda f: [("encoder_count", ctypes.c_int16 * 6)] + f[1:], "sizeof"),  # a field narrowed
        (lambda f: f[:-1], "fields differ"),  # a field missing (padding keeps the size)
    ],
)
def test_sim_abi_mismatch_is_a_clear_error(mutate, message):
    sil = sil_abi.load_sil()
    bad = _variant(sil_abi.Sensors, mutate)
    with pytest.raises(sil_abi.AbiError, match=message):
        sil_abi.check_layout(sil.edarm_sil_layout, {0: ("edarm_sensors", bad)}, "firmware SIL library")


def test_sim_abi_same_size_but_moved_field_is_caught():
    plant = sil_abi.load_plant()
    f = list(sil_abi.Link._fields_)
    f[6], f[7] = f[7], f[6]  # rx_per_tick <-> tx_per_tick: same size, other order
    bad = type("Link", (ctypes.Structure,), {"_fields_": f})
    with pytest.raises(sil_abi.AbiError, match="plant_link fields differ"):
        sil_abi.check_layout(plant.plant_layout, {3: ("plant_link", bad)}, "plant library")


def test_sim_abi_no_other_copy_of_the_structs():
    """One binding: no other Python file declares a ctypes mirror of the SIL/plant structs."""
    offenders = []
    for path in REPO.rglob("*.py"):
        rel = path.relative_to(REPO)
        if rel.parts[0] in (".venv", ".venv310", "build") or rel in (
            pathlib.Path("hil_sim/sil_abi.py"),
            pathlib.Path(__file__).relative_to(REPO),
        ):
            continue
        text = path.read_text(errors="replace")
        if re.search(r'"(encoder_count|host_connected|rx_per_tick|stuck_speed_cps)"', text) and "Structure" in text:
            offenders.append(str(rel))
    assert offenders == [], offenders
