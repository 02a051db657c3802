"""What an input path is, checked before anything opens it (a FIFO would block ``open`` forever)."""

from __future__ import annotations

import os
import stat
from pathlib import Path


def file_problem(path: str | Path) -> str | None:
    """None when ``path`` is a regular file (or a link to one); else what it is instead, e.g. "does not exist",
    "is a directory", "is a FIFO (named pipe), not a regular file"."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "does not exist"
    except OSError as exc:
        return f"cannot be read ({exc.strerror})"
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a directory"
    kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode)
            else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "a special file")
    return f"is {kind}, not a regular file"
