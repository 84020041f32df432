"""The golden vectors through the real firmware Board (SIL library in the emulator).

The fake board of the C++ test has a state the vectors set (two joints homed, a 4-slot
queue); the real board boots with nothing homed. So this runner compares what does not
depend on board state and checks the safety property everywhere:

* replies (ok / err / hello with a seq or `-`) come in the same number and order, with the
  same seq; telemetry, fault and event lines are not compared;
* a protocol-level error (E_CRC, E_SEQ, E_TOO_LONG, E_SYNTAX, E_UNKNOWN, E_JOINT, E_VALUE)
  must be identical, details included; where the vectors expect `ok` or a board refusal,
  the real board may answer `ok` or any board refusal (E_RANGE, E_NOT_HOMED, E_VALUE, ...);
* after a step answered only with errors (or not at all), no joint's reference moved: none
  of these frames moved a motor (checked until the vector's first accepted move / step /
  home / q, after which the arm may be in motion).

Vectors that begin with a framed `hello` run on a board that was homed first (in a session
of its own, which the vector's hello ends), so that a wrongly accepted move would really
move; the others run on a freshly booted board. Vectors tagged `fake` or using `! set`
(fake-board state) are skipped.
"""

from __future__ import annotations

import pytest

import edarm_protocol as P
import pathlib

GOLDEN_VECTORS = pathlib.Path(__file__).resolve().parents[1] / "golden" / "protocol_vectors.txt"

PROTOCOL_LEVEL = {"E_CRC", "E_SEQ", "E_TOO_LONG", "E_SYNTAX", "E_UNKNOWN", "E_JOINT", "E_VALUE"}
# E_VALUE is also a board refusal (a queued segment faster than the speed limit, a move on a
# joint whose controller is off), so only the others may never replace an ok.
PROTOCOL_ONLY = PROTOCOL_LEVEL - {"E_VALUE"}

try:
    from hil_sim.emulator import Emulator, SimError
except Exception as exc:  # emulator not importable in this checkout
    Emulator = None
    IMPORT_ERROR = str(exc)


def _emulator():
    if Emulator is None:
        pytest.skip(f"hil_sim emulator not importable ({IMPORT_ERROR}); build it with `make sil`")
    try:
        return Emulator(seed=1)
    except SimError as exc:
        pytest.skip(f"firmware SIL library unavailable ({exc}); run `make sil` (needs g++)")


def _replies(data: bytes):
    out = []
    for line in data.split(b"\n"):
        if not line:
            continue
        p = P.parse_line(line)
        assert not isinstance(p, (P.Corrupt, P.Unframed)), f"board wrote {line!r}"
        if isinstance(p, (P.Ok, P.Err, P.Hello)):
            out.append(p)
    return out


def _references(em):
    return [round(em.probe(n)["reference"], 3) for n in em.names]


HOMED = 5  # HomingState::Homed in the probe


def _home(em):
    """Home every joint, polling status so the host watchdog stays fed; then let it settle."""
    em.host_write(P.encode_frame(1, "hello") + P.encode_frame(2, "home"))
    seq = 3
    for _ in range(1000):  # 200 s of virtual time at most
        em.run(200)
        em.host_write(P.encode_frame(seq, "status"))
        seq += 1
        em.host_read()
        if all(em.probe(n)["homing"] == HOMED for n in em.names):
            break
    else:
        pytest.fail("the emulated arm did not home")
    em.run(2000)
    em.host_read()


def _vectors():
    return [
        v
        for v in P.load_golden_vectors(GOLDEN_VECTORS)
        if "fake" not in v.tags and not any(st.kind == "set" for st in v.steps)
    ]


@pytest.mark.parametrize("vector", _vectors(), ids=lambda v: v.name)
def test_golden_vector_on_real_board(vector):
    em = _emulator()
    try:
        em.host_open()
        em.run(20)
        boot = _replies(em.host_read())
        assert boot and isinstance(boot[0], P.Hello) and boot[0].seq is None
        assert boot[0].joints == tuple(j.name for j in vector.fixture.joints)
        first = vector.steps[0] if vector.steps else None
        if first and first.kind == "send" and b" hello*" in first.data:
            _home(em)
        moving_allowed = False  # set once the board accepted a command that moves
        for i, st in enumerate(vector.steps):
            before = _references(em)
            if st.kind == "send":
                em.host_write(st.data)
                em.run(40 + len(st.data))  # the link carries a few hundred bytes per tick
            elif st.kind == "tick":
                em.run(int(st.args[0]))
            elif st.kind == "connect":
                em.host_open()
                em.run(20)
            elif st.kind == "disconnect":
                em.host_close()
                em.run(20)
            got = _replies(em.host_read())
            want = [p for p in map(P.parse_line, st.expect_lines) if isinstance(p, (P.Ok, P.Err, P.Hello))]
            where = f"{vector.name} step {i + 1}"
            assert len(got) == len(want), f"{where}: got {[g.raw for g in got]}, want {[w.raw for w in want]}"
            for g, w in zip(got, want):
                assert type(g) is type(w) or {type(g), type(w)} <= {P.Ok, P.Err}, f"{where}: {g.raw!r} vs {w.raw!r}"
                assert g.seq == w.seq, f"{where}: {g.raw!r} vs {w.raw!r}"
                if isinstance(w, P.Err) and w.code in PROTOCOL_LEVEL:
                    assert isinstance(g, P.Err) and (g.code, g.detail) == (w.code, w.detail), (
                        f"{where}: {g.raw!r} vs {w.raw!r}"
                    )
                elif isinstance(g, P.Err):
                    assert g.code not in PROTOCOL_ONLY, f"{where}: {g.raw!r} vs {w.raw!r}"
            words = st.data.split(b" ")
            if (
                len(words) > 1
                and words[1].split(b"*")[0] in (b"move", b"step", b"home", b"q")
                and any(isinstance(g, P.Ok) for g in got)
            ):
                moving_allowed = True
            if st.kind == "send" and all(isinstance(w, P.Err) for w in want) and not moving_allowed:
                assert _references(em) == before, f"{where}: a reference moved"
    finally:
        em.close()


def _exchange(em, seq, *words):
    em.host_write(P.encode_frame(seq, *words))
    em.run(40)
    got = [r for r in _replies(em.host_read()) if r.seq == seq]
    assert len(got) == 1, got
    return got[0]


def test_real_board_refusals_name_the_joint_and_the_reason():
    """The details only the real board can show: a queued segment faster than the speed
    limit (reason=speed) and a move on a joint the queue is playing (reason=streaming)."""
    em = _emulator()
    try:
        em.host_open()
        em.run(20)
        _home(em)
        base = round(em.probe("base")["reference"])
        assert isinstance(_exchange(em, 500, "hello", "00C0FFEE"), P.Hello)
        too_fast = _exchange(
            em, 501, "q", 10, f"shoulder={round(em.probe('shoulder')['reference'])}", f"base={base + 5000}"
        )
        assert isinstance(too_fast, P.Err) and too_fast.code == "E_VALUE", too_fast.raw
        assert too_fast.detail == {"joint": "base", "reason": "speed"}, too_fast.raw
        assert isinstance(_exchange(em, 502, "q", 2000, f"base={base + 100}"), P.Ok)
        busy = _exchange(em, 503, "move", f"elbow={round(em.probe('elbow')['reference'])}", f"base={base}")
        assert isinstance(busy, P.Err) and busy.code == "E_BUSY", busy.raw
        assert busy.detail == {"joint": "base", "reason": "streaming"}, busy.raw
    finally:
        em.close()
