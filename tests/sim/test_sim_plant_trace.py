"""The plant's trajectory is pinned: a seeded open-loop run (random drive, brake and coast on
every joint; payload, external torques, a jam and a supply sag switched on part-way) must
reproduce a recorded trace. The speed work on the plant keeps its arithmetic bit-identical;
this is the before/after check, and it stops a later change from moving the physics unnoticed.

The golden file holds a SHA-256 over the full state after every run call (positions, speeds,
motor side, currents, counters) and, for a readable failure, every 10th sample of the position
and current. On x86-64 glibc (where it was recorded) the digest must match exactly; a different
libm may round sin/cos/exp differently in the last bit, so elsewhere the samples are compared
to 1e-9 relative instead.

Regenerate (only for a deliberate physics change, and say so in the commit):
    .venv/bin/python tests/sim/test_sim_plant_trace.py --write
"""

from __future__ import annotations

import hashlib
import json
import pathlib
import platform
import random
import sys

import pytest

GOLDEN = pathlib.Path(__file__).with_name("plant_trace_golden.json")
SCENARIOS = {
    "nominal": None,
    "realistic": "realistic",  # backlash, edge error, sensor noise, ADC quantum, Stribeck, tick jitter
    "backlash": "backlash_counts=8,stribeck_speed_cps=20",
}
CHUNKS = 400


def _plant(fidelity):
    from edarm_config import load_config
    from hil_sim.params import load_params
    from hil_sim.plant import Plant

    config = load_config()
    params = load_params(joint_names=config.joint_names)
    if fidelity:
        params = params.with_fidelity(fidelity)
    return Plant(config, params, seed=3)


def run_scenario(fidelity) -> dict:
    from hil_sim.plant import BRIDGE_BRAKE, BRIDGE_COAST, BRIDGE_DRIVE

    pl = _plant(fidelity)
    st = pl.state
    n = len(pl.names)
    rng = random.Random(5)
    digest = hashlib.sha256()
    samples = []
    for k in range(CHUNKS):
        for j in range(n):
            r = rng.random()
            mode = BRIDGE_DRIVE if r < 0.7 else (BRIDGE_BRAKE if r < 0.85 else BRIDGE_COAST)
            pl.set_manual(j, rng.uniform(-1.0, 1.0), mode)
        if k == 60:
            pl.inputs.joint[1].ext_sine_amp, pl.inputs.joint[1].ext_sine_hz = 0.4, 3.0
        if k == 100:
            pl.inputs.payload_kg = 0.8
        if k == 200:
            pl.inputs.joint[2].ext_torque = 0.5
        if k == 250:
            pl.inputs.joint[3].jammed = 1
        if k == 300:
            pl.inputs.supply_v = 9.0
        pl.run(rng.randint(1, 30))
        for field in (st.q, st.qd, st.qm, st.qmd, st.current_a, st.counts, st.encoder):
            digest.update(bytes(field))
        if k % 10 == 0:
            samples.append([st.counts[j] for j in range(n)] + [st.current_a[j] for j in range(n)])
    return {"ticks": int(st.tick), "sha256": digest.hexdigest(), "samples": samples}


def _exact_platform() -> bool:
    return platform.machine() in ("x86_64", "AMD64") and platform.libc_ver()[0] == "glibc"


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_sim_plant_trace_matches_the_recorded_one(name):
    golden = json.loads(GOLDEN.read_text())[name]
    got = run_scenario(SCENARIOS[name])
    assert got["ticks"] == golden["ticks"]
    if _exact_platform():
        assert got["sha256"] == golden["sha256"], "the plant's trajectory moved (bit level); see the module docstring"
    assert len(got["samples"]) == len(golden["samples"])
    for i, (row, want) in enumerate(zip(got["samples"], golden["samples"])):
        assert row == pytest.approx(want, rel=1e-9, abs=1e-9), f"sample {i} (every 10th run call)"


def test_sim_plant_trace_sees_a_one_ulp_change():
    """The digest is sensitive: nudging one moving joint's position by 1e-12 (relative) changes it."""
    from hil_sim.plant import BRIDGE_DRIVE

    def digest(nudge):
        pl = _plant(None)
        pl.set_manual(0, 0.5, BRIDGE_DRIVE)
        pl.run(50)
        if nudge:
            pl.state.q[0] *= 1.0 + 1e-12
        pl.run(50)
        return hashlib.sha256(bytes(pl.state.q) + bytes(pl.state.qd)).hexdigest()

    assert digest(False) == digest(False)
    assert digest(False) != digest(True)


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(__doc__)
    GOLDEN.write_text(json.dumps({name: run_scenario(f) for name, f in SCENARIOS.items()}, indent=0) + "\n")
    print(f"wrote {GOLDEN}")
