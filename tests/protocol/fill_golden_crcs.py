"""Maintenance tool for tests/golden/protocol_vectors.txt (not a test).

The golden vectors are written by hand from docs/protocol.md; only the mechanical parts are
filled in by this tool, in place, so that the file holds literal bytes afterwards:

    *@@@@            at the end of a line   -> the CRC of the text before the '*'
    *@{TEXT}         at the end of a line   -> the CRC of TEXT (a frame whose body was damaged)
    want=@@@@        in an expected line    -> the CRC of the body of the last '>' frame
    {zeros-to:N}     in a '>' line          -> zeros so that the finished line is N bytes long
    {CHAR*N}         in a '>' line          -> CHAR repeated N times
    @burst SEED N    a whole line           -> N seeded random bytes (then a '\\n') as '>hex',
                                              followed by the replies the framing rules of
                                              docs/protocol.md give for them
    @hex TEXT        a whole line           -> '>hex' of TEXT with the escapes \\t \\r \\n \\xHH;
                                              '*@@@@' / '*@lower@' in it -> the CRC (upper / lower
                                              case) of the text before it

The CRC is CRC-32/ISO-HDLC from zlib (independent of the codec under test), 8 upper-case hex
digits. The burst replies come from the few framing rules below, written from the spec, not
from either implementation.
Run:  .venv/bin/python tests/protocol/fill_golden_crcs.py [FILE]
"""

from __future__ import annotations

import pathlib
import random
import re
import sys
import zlib

MAX_LINE = 159
HEX = b"0123456789ABCDEFabcdef"
CRC_DIGITS = 8


def crc(data: bytes) -> str:
    return "%08X" % (zlib.crc32(data) & 0xFFFFFFFF)


def hex_text(text: str) -> bytes:
    """The bytes of an '@hex' line: escapes decoded, CRC placeholders filled."""
    data = text.encode("latin-1").decode("unicode_escape").encode("latin-1")
    for mark, case in ((b"*@@@@", str.upper), (b"*@lower@", str.lower)):
        i = data.find(mark)
        if i >= 0:
            data = data[:i] + b"*" + case(crc(data[:i])).encode() + data[i + len(mark) :]
    return data


def burst_replies(data: bytes) -> list[str]:
    """Replies to a byte stream that holds no valid frame (spec: Framing)."""
    out, buf, overflow = [], bytearray(), False
    for b in data:
        if b in (0x0A, 0x0D):
            if overflow:
                out.append(f"err - E_TOO_LONG max={MAX_LINE}")
            elif buf:
                line = bytes(buf)
                star = line.rfind(b"*")
                if star >= 0:
                    if len(line) - star == 1 + CRC_DIGITS and all(c in HEX for c in line[star + 1 :]):
                        if int(line[star + 1 :], 16) == int(crc(line[:star]), 16):
                            raise SystemExit("burst holds a valid frame: pick another seed")
                        out.append(f"err - E_CRC reason=mismatch want={crc(line[:star])}")
                    else:
                        out.append("err - E_CRC reason=malformed")
                elif all(0x20 <= c <= 0x7E for c in line) and not line.strip(b" "):
                    pass  # a line of spaces: ignored
                elif line.strip(b" ") in (b"hello", b"status", b"help"):
                    raise SystemExit("burst holds a command: pick another seed")
                else:
                    out.append("err - E_CRC reason=missing")
            buf, overflow = bytearray(), False
        elif not overflow:
            if len(buf) >= MAX_LINE:
                overflow = True
            else:
                buf.append(b)
    return out


def finish(line: str) -> str:
    return line + "*" + crc(line.encode("latin-1"))


def fill(text: str) -> str:
    out, last_body = [], b""
    for line in text.split("\n"):
        m = re.fullmatch(r"@burst (\d+) (\d+)", line)
        if m:
            rng = random.Random(int(m.group(1)))
            data = bytes(rng.randrange(256) for _ in range(int(m.group(2)))) + b"\n"
            out.append(">hex " + data.hex(" "))
            out += ["< " + finish(r) for r in burst_replies(data)]
            continue
        if line.startswith("@hex "):
            data = hex_text(line[5:])
            out.append(">hex " + data.hex(" "))
            star = data.rfind(b"*")
            last_body = data[:star] if star >= 0 else data
            continue
        if line.startswith("> "):
            line = re.sub(r"\{(.)\*(\d+)\}", lambda m: m.group(1) * int(m.group(2)), line)
            m = re.search(r"\{zeros-to:(\d+)\}", line)
            if m:
                target = int(m.group(1))
                bare = line[2:].replace(m.group(0), "")
                if bare.endswith("*@@@@"):
                    bare = bare[:-5] + "*" + "X" * CRC_DIGITS
                line = line.replace(m.group(0), "0" * (target - len(bare)))
        if line.startswith("< "):
            line = line.replace("want=@@@@", "want=" + crc(last_body))
        if line.startswith(("> ", "< ")):
            m = re.search(r"\*@\{(.*)\}$", line)
            if m:
                line = line[: m.start()] + "*" + crc(m.group(1).encode("latin-1"))
            elif line.endswith("*@@@@"):
                line = line[:2] + finish(line[2:-5])
        if line.startswith("> "):
            payload = line[2:].encode("latin-1")
            star = payload.rfind(b"*")
            last_body = payload[:star] if star >= 0 else payload
        out.append(line)
    return "\n".join(out)


def main() -> int:
    path = (
        pathlib.Path(sys.argv[1])
        if len(sys.argv) > 1
        else pathlib.Path(__file__).resolve().parents[1] / "golden" / "protocol_vectors.txt"
    )
    new = fill(path.read_text(encoding="latin-1"))
    tmp = path.with_suffix(".tmp")
    tmp.write_text(new, encoding="latin-1")
    tmp.replace(path)
    print(f"filled {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
