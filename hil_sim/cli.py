"""`edarm-sim` placeholder until the emulator lands (issue: emulator)."""

import sys


def main(argv=None) -> int:
    print("edarm-sim: the emulator is not built yet (placeholder until the emulator issue lands)", file=sys.stderr)
    return 2
