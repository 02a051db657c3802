"""``render``: a leaderboard document as a Markdown page, the HTML page or JSON."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .html_page import render_html
from .markdown_page import render_markdown
from .store import LeaderboardError


def render(doc: dict[str, Any], fmt: str, sort: str = "movable_iou", path: Path | None = None, page: str = "main",
           main_size: str = "full") -> str:
    """``doc`` as md (``page`` main or ablations), html (one page holding both) or json; ``path``: the
    leaderboard file (its ``scores/`` beside it) for the marks; ``main_size``: the size name the main table ranks."""
    if fmt == "md":
        return render_markdown(doc, sort, path, page, main_size)
    if fmt == "html":
        if page != "main":
            raise LeaderboardError("--page ablations is Markdown only; the HTML page holds the ablations too")
        return render_html(doc, path, main_size, sort)
    if fmt == "json":
        return json.dumps(doc, indent=1) + "\n"
    raise LeaderboardError(f"--format must be md, html or json, got {fmt!r}")
