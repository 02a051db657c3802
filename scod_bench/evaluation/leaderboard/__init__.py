"""The leaderboard: its JSON store (``store``: schema ``schemas/leaderboard.schema.json``, submit, validate,
retire, the stored entries' per-tuple scores) and its pages (``tables``: what the pages show; ``markdown_page``,
``html_page``; ``pages.render``). No simulator.

``submit`` runs the evaluator itself (numbers in a submission are never trusted), refuses a dataset/version
mismatch and an exact duplicate, records the entry's track, training data and the release revision of the
scored split, and rewrites the file atomically under a lock file (``<path>.lock``), so concurrent submits all
land. ``retire`` flags the entries of a checkpoint that leaves the tree as ablations and records in their notes
its sha256 and the commit that restores it. The pages are pure functions of the document (and, for the
significance marks and size breakdowns, of the ``scores/`` folder beside the file).
"""

from .html_page import render_html
from .markdown_page import render_markdown
from .pages import render
from .store import (
    DEFAULT_PATH, MIGRATED_TRAINING_DATA, SCHEMA_PATH, SCHEMA_VERSION, SHORT_NAME_MAX, TRACKS, LeaderboardError,
    Method, Retirement, Submission, backfill_scores, compare_entries, content_of, entry_scores, find_entry, load,
    load_schema, migrate, missing_scores, new_leaderboard, release_of, retire, short_name_of, submit, track_of, url_of, validate,
)
from .tables import MAIN_SPLITS, SPLIT_ORDER, entry_roles, format_metric, main_table, significance_marks

__all__ = [
    "DEFAULT_PATH", "MAIN_SPLITS", "MIGRATED_TRAINING_DATA", "SCHEMA_PATH", "SCHEMA_VERSION", "SHORT_NAME_MAX",
    "SPLIT_ORDER", "TRACKS", "LeaderboardError", "Method", "Retirement", "Submission", "backfill_scores",
    "compare_entries", "content_of", "entry_roles", "entry_scores", "find_entry", "format_metric", "load",
    "load_schema", "main_table", "migrate", "missing_scores", "new_leaderboard", "release_of", "render", "render_html",
    "render_markdown", "retire", "short_name_of", "significance_marks", "submit", "track_of", "url_of", "validate",
]
