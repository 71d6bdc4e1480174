"""Processes started at one moment: each signals it is ready, then waits for the go file."""

from __future__ import annotations

import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

#: Prepended to the child's code: its argv[1] is its ready file, argv[2] the go file, its own
#: arguments follow.
_BARRIER = (
    "import sys, time\nfrom pathlib import Path\nPath(sys.argv[1]).touch()\n"
    "while not Path(sys.argv[2]).exists():\n    time.sleep(0.005)\n"
)


def run_together(
    code: str, args: Sequence[Sequence[str]], folder: Path, env: dict[str, str] | None = None
) -> list[tuple[int, str, str]]:
    """Run ``code`` in one Python process per item of ``args`` (its ``sys.argv[3:]``), all
    released at once when every one has started; (exit status, stdout, stderr) of each."""
    go = folder / "go"
    pipe = subprocess.PIPE
    procs = []
    for i, a in enumerate(args):
        argv = [sys.executable, "-c", _BARRIER + code, str(folder / f"ready{i}"), str(go), *a]
        procs.append(subprocess.Popen(argv, env=env, stdout=pipe, stderr=pipe, text=True))
    while not all((folder / f"ready{i}").exists() for i in range(len(procs))):
        if any(p.poll() is not None for p in procs):
            break  # one failed at start: its status and stderr say why
        threading.Event().wait(0.01)
    go.touch()
    outs = [p.communicate(timeout=300) for p in procs]
    return [(p.returncode, o, e) for p, (o, e) in zip(procs, outs, strict=True)]
