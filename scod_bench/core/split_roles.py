"""What each split of a version is for, read from its spec (``splits/<version>/<name>.json``).

Every spec states ``"role"``: ``"training"``, ``"validation"`` or ``"test"``; a test spec also states
``"table_order"`` (its column in the leaderboard's tables and ``evaluate-all``'s report, ascending) and
``"main_table"`` (whether the leaderboard's main table and the paper's Table 1 columns show it). Tables,
the demo and ``evaluate-all`` read the roles here, so adding a test split is one spec file plus ``pin``.
No simulator import.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache

from .errors import ConfigError
from .spec_paths import RELEASE_FILE, splits_dir

ROLES = ("training", "validation", "test")


@dataclass(frozen=True)
class SplitRole:
    """One split's role as its spec states it."""

    split: str
    role: str  # one of ROLES
    table_order: int | None = None  # test splits: column order in tables
    main_table: bool = False  # test splits: shown in the main table


@lru_cache(maxsize=None)
def split_roles(version: str = "v1") -> tuple[SplitRole, ...]:
    """The role of every split of ``version`` (base version; ``v1+res256`` reads ``v1``), by split name."""
    base = version.partition("+")[0]
    roles = []
    for path in sorted((splits_dir() / base).glob("*.json")):
        if path.name == RELEASE_FILE:
            continue
        doc = json.loads(path.read_text())
        role = doc.get("role")
        if role not in ROLES:
            raise ConfigError(f"{path}: \"role\" is {role!r}; set it to one of {', '.join(ROLES)}")
        if role == "test" and not isinstance(doc.get("table_order"), int):
            raise ConfigError(f"{path}: a test split needs an integer \"table_order\" (its column in the tables)")
        roles.append(SplitRole(path.stem, role, doc.get("table_order"), bool(doc.get("main_table", False))))
    return tuple(roles)


def splits_with_role(role: str, version: str = "v1") -> tuple[str, ...]:
    """The splits of ``role``: test splits in the order tables show them, the others by name."""
    if role not in ROLES:
        raise ConfigError(f"unknown split role {role!r}; roles: {', '.join(ROLES)}")
    chosen = [r for r in split_roles(version) if r.role == role]
    return tuple(r.split for r in sorted(chosen, key=lambda r: (r.table_order or 0, r.split)))


def main_table_splits(version: str = "v1") -> tuple[str, ...]:
    """The test splits of the leaderboard's main table, in table order."""
    main = {r.split for r in split_roles(version) if r.role == "test" and r.main_table}
    return tuple(s for s in splits_with_role("test", version) if s in main)


def validation_split(version: str = "v1") -> str:
    """The one split for model selection and fitting (never a test split)."""
    vals = [r.split for r in split_roles(version) if r.role == "validation"]
    if len(vals) != 1:
        raise ConfigError(f"version {version} has {len(vals)} validation splits ({', '.join(vals) or 'none'}); "
                          "exactly one spec may say \"role\": \"validation\"")
    return vals[0]


TEST_SPLITS = splits_with_role("test")
"""v1's test splits, in table order: in distribution, then the held-out factors together (unseen scenes,
objects and a 90 degree field of view), then each factor alone."""
MAIN_TEST_SPLITS = main_table_splits()
"""v1's splits of the leaderboard's main table and the paper's Table 1 columns."""
VALIDATION_SPLIT = validation_split()
"""Model selection and fitting (``--val`` of ``train`` and ``calibrate``)."""
