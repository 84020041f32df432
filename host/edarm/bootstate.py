"""The boot-id state file: which boot id each port's board had at the last edarm command,
so a board that restarted in between (position lost) draws a warning.

$EDARM_STATE_DIR, else $XDG_CACHE_HOME/edarm, else ~/.cache/edarm; best effort: a missing
or unwritable directory only loses the warning.
"""

from __future__ import annotations

import json
import os
import pathlib
import tempfile

import edarm_protocol as proto


def state_file() -> pathlib.Path:
    base = os.environ.get("EDARM_STATE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "edarm"
    )
    return pathlib.Path(base) / "boot_ids.json"


def remember_boot(url: str, hello: proto.Hello, warn) -> None:
    """Warn when the board restarted since the last edarm command on this port (position lost).

    Best effort: a missing or unwritable cache only loses the warning."""
    path = state_file()
    try:
        seen = json.loads(path.read_text()) if path.exists() else {}
        if not isinstance(seen, dict):
            seen = {}
    except (OSError, ValueError):
        seen = {}
    boot = f"{hello.boot_id:08x}"
    old = seen.get(url)
    if old is not None and old != boot:
        warn(
            f"the board on {url} restarted since the last command (boot id {old} -> {boot}, "
            f"reset cause {hello.reset_cause}): position is lost, home again"
        )
    if old == boot:
        return
    seen[url] = boot
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".boot_ids-")
        with os.fdopen(fd, "w") as fh:
            json.dump(seen, fh)
        os.replace(tmp, path)
    except OSError:
        pass
