"""Shared output of the per-split bench scripts: one Markdown row per split directory."""

from __future__ import annotations

import json
from pathlib import Path


def print_split_table(stats: dict[str, dict], cols: list[str], json_out: Path | None = None) -> None:
    """Print ``stats`` (split dir -> column -> number or None) as a Markdown table; optionally write it as JSON."""
    print("| split | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for name, s in stats.items():
        print(f"| {Path(name).name} | " + " | ".join("–" if s[c] is None else f"{s[c]:g}" for c in cols) + " |")
    if json_out:
        json_out.write_text(json.dumps(stats, indent=2) + "\n")
