"""Test helper: start a command and SIGKILL its process group once a file appears."""

import os
import signal
import subprocess
import time
from pathlib import Path


def kill_when_exists(cmd: list[str], path: Path, timeout_s: float = 300.0) -> None:
    """Run ``cmd``; as soon as ``path`` exists (or the command ends, or the timeout passes) kill it."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + timeout_s
    while not path.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()
