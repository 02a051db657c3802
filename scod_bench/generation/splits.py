"""Versioned split specs (``splits/<version>/<name>.json``) and the per-index plan.

A spec names everything that shapes a split; tuple *i* of a split is a pure
function of (version, split name, i): its scene, its target outcome and the
seeds of its attempts all derive from those three values (``plan_tuple``).
No simulator import.

A *variant* changes how a version's splits are rendered, not what is sampled:
``splits/<version>/variants/<name>.json`` overrides spec fields (``resolution``),
and ``load_spec(split, "v1+res256")`` applies it. A variant's tuples use the same
seeds as the base version (same scenes, start states and action sequences); their
ids, manifest and card carry the variant's version label (``v1+res256``).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

from scod_bench.catalogue import load_catalogue
from scod_bench.core.errors import ConfigError
from scod_bench.core.seeding import derive_seed, rng_for
from scod_bench.core.spec_paths import RELEASE_FILE, splits_dir  # noqa: F401  (splits_dir: re-exported)
from scod_bench.core.tuples import OUTCOMES
from scod_bench.data.split_format import is_split_name
from scod_bench.sim.randomize import Randomization

from .base_drift import BaseDrift
from .blocked_change import BlockedChange
from .object_nudge import ObjectNudge

KINDS = ("procedural", "sc-experiment")
VARIANT_SEP = "+"
VARIANT_FIELDS = ("resolution",)  # what a variant may override


@dataclass(frozen=True)
class SplitSpec:
    """One split of one dataset version (fields mirror the JSON file)."""

    name: str
    version: str
    kind: str  # "procedural" | "sc-experiment"
    generator_version: str
    scene_families: tuple[str, ...]
    palettes: tuple[str, ...]
    layout_seeds: tuple[int, int]  # [start, stop) of scene seeds
    object_set: str
    fov_deg: float
    resolution: int
    dofs: tuple[str, ...]
    sizes: dict[str, int]  # "mini" | "full" -> number of tuples
    outcome_mix: dict[str, float]
    exclude_ambiguous: bool
    tuples_per_scene: int
    shard_size: int
    max_attempts: int
    variant: str | None = None  # e.g. "res256": fields overridden by splits/<version>/variants/<variant>.json
    randomization: Randomization | None = None
    """Domain randomization of every tuple's look (``sim.randomize``; train-dr); None: the palettes' look."""
    base_drift: BaseDrift | None = None
    """Procedural splits only: the second view of identical and moved tuples is rendered from a base pose
    drifted as an SC-experiment's two orders leave it (``base_drift``; train-dr-drift); None: one frame twice."""
    blocked_change: BlockedChange | None = None
    """Procedural splits only: a share of different tuples change the robot only as much as a blocked
    SC-experiment leaves it (``blocked_change``; train-dr-blocked); None: large changes only."""
    object_nudge: ObjectNudge | None = None
    """Procedural splits only: a share of moved tuples move their objects only as far as an SC-experiment's
    arm nudges them (``object_nudge``; train-dr-nudge); None: large moves only."""

    def size(self, size: str | int) -> int:
        """Number of tuples for ``size`` ("mini", "full" or an integer)."""
        if isinstance(size, int) or re.fullmatch(r"[0-9]{1,9}", str(size)):  # ASCII digits: "３" is not 3
            n = int(size)
            if n <= 0:
                raise ConfigError(f"--size must be positive, got {n}")
            return n
        if size not in self.sizes:
            raise ConfigError(f"unknown size '{size}' for split {self.name}; use one of {sorted(self.sizes)} or a number")
        return self.sizes[size]

    @property
    def data_version(self) -> str:
        """Version label of the data: ``v1``, or ``v1+res256`` for a variant (seeds use ``version``)."""
        return f"{self.version}{VARIANT_SEP}{self.variant}" if self.variant else self.version

    @property
    def dataset_id(self) -> str:
        return f"{self.data_version}/{self.name}"


def parse_version(version: str) -> tuple[str, str | None]:
    """``"v1+res256"`` -> ``("v1", "res256")``; ``"v1"`` -> ``("v1", None)``."""
    base, sep, variant = version.partition(VARIANT_SEP)
    if sep and not variant:
        raise ConfigError(f"version '{version}' names no variant after '{VARIANT_SEP}'; e.g. v1{VARIANT_SEP}res256")
    return base, (variant or None)


def list_splits(version: str = "v1") -> list[str]:
    d = splits_dir() / parse_version(version)[0]
    return sorted(p.stem for p in d.glob("*.json") if p.name != RELEASE_FILE) if d.is_dir() else []


def list_variants(version: str = "v1") -> list[str]:
    d = splits_dir() / parse_version(version)[0] / "variants"
    return sorted(p.stem for p in d.glob("*.json")) if d.is_dir() else []


def _variant_overrides(base: str, variant: str) -> dict:
    path = splits_dir() / base / "variants" / f"{variant}.json"
    if not path.exists():
        known = ", ".join(f"{base}{VARIANT_SEP}{v}" for v in list_variants(base)) or "none"
        raise ConfigError(f"unknown variant '{variant}' of version '{base}' (known: {known})")
    d = json.loads(path.read_text())
    overrides = d.get("overrides", {})
    bad = sorted(set(overrides) - set(VARIANT_FIELDS))
    if d.get("name") != variant or bad or not overrides:
        raise ConfigError(f"{path}: needs \"name\": \"{variant}\" and \"overrides\" of some of {VARIANT_FIELDS}"
                          + (f" (not {bad})" if bad else ""))
    return {"resolution": int(overrides["resolution"])} if "resolution" in overrides else {}


def load_spec(name: str, version: str = "v1") -> SplitSpec:
    """Load and validate ``splits/<version>/<name>.json`` (``version`` may name a variant: ``v1+res256``)."""
    base, variant = parse_version(version)
    if not is_split_name(name):
        known = ", ".join(list_splits(base)) or "none"
        raise ConfigError(f"split {str(name)[:60]!r} is not a split name (known: {known})")
    path = splits_dir() / base / f"{name}.json"
    if not path.exists() or path.name == RELEASE_FILE:
        known = ", ".join(list_splits(base)) or "none"
        raise ConfigError(f"unknown split '{name}' in version '{base}' (known: {known})")
    d = json.loads(path.read_text())
    spec = SplitSpec(
        name=d["name"], version=d["version"], kind=d["kind"], generator_version=d["generator_version"],
        scene_families=tuple(d["scene_families"]), palettes=tuple(d["palettes"]),
        layout_seeds=(int(d["layout_seeds"][0]), int(d["layout_seeds"][1])), object_set=d["object_set"],
        fov_deg=float(d["fov_deg"]), resolution=int(d["resolution"]), dofs=tuple(d["dofs"]),
        sizes={k: int(v) for k, v in d["sizes"].items()}, outcome_mix={k: float(v) for k, v in d["outcome_mix"].items()},
        exclude_ambiguous=bool(d["exclude_ambiguous"]), tuples_per_scene=int(d["tuples_per_scene"]),
        shard_size=int(d["shard_size"]), max_attempts=int(d["max_attempts"]),
        randomization=None if d.get("randomization") is None else Randomization.from_dict(d["randomization"]),
        base_drift=None if d.get("base_drift") is None else BaseDrift.from_dict(d["base_drift"]),
        blocked_change=None if d.get("blocked_change") is None else BlockedChange.from_dict(d["blocked_change"]),
        object_nudge=None if d.get("object_nudge") is None else ObjectNudge.from_dict(d["object_nudge"]),
    )
    _validate(spec, path)
    return replace(spec, variant=variant, **_variant_overrides(base, variant)) if variant else spec


def _validate(spec: SplitSpec, path: Path) -> None:
    if spec.name != path.stem or spec.version != path.parent.name:
        raise ConfigError(f"{path}: name/version fields do not match the file's place")
    if spec.kind not in KINDS:
        raise ConfigError(f"{path}: kind must be one of {KINDS}")
    if spec.base_drift is not None and spec.kind != "procedural":
        raise ConfigError(f"{path}: base_drift applies to procedural splits only (an SC-experiment's drift is simulated)")
    if spec.blocked_change is not None and spec.kind != "procedural":
        raise ConfigError(f"{path}: blocked_change applies to procedural splits only (an SC-experiment's block is simulated)")
    if spec.object_nudge is not None and spec.kind != "procedural":
        raise ConfigError(f"{path}: object_nudge applies to procedural splits only (an SC-experiment's push is simulated)")
    cat = load_catalogue()
    for f in spec.scene_families:
        cat.family(f)
    for p in spec.palettes:
        cat.palette(p)
    cat.object_set(spec.object_set)
    if set(spec.outcome_mix) - set(OUTCOMES) or not any(v > 0 for v in spec.outcome_mix.values()):
        raise ConfigError(f"{path}: outcome_mix must weight some of {OUTCOMES}")


@dataclass(frozen=True)
class TuplePlan:
    """What tuple ``index`` of a split must be: its scene and target outcome."""

    index: int
    tuple_id: str
    family: str
    scene_seed: int
    target: str

    def attempt_seed(self, spec: SplitSpec, attempt: int) -> int:
        return derive_seed(spec.version, spec.name, self.index, attempt)


@lru_cache(maxsize=32)
def _schedule(mix: tuple[tuple[str, float], ...], n: int) -> tuple[str, ...]:
    """Smooth weighted round robin over outcomes: every prefix is as balanced as possible."""
    total = sum(w for _, w in mix)
    current = {o: 0.0 for o, _ in mix}
    out = []
    for _ in range(n):
        for o, w in mix:
            current[o] += w
        best = max(mix, key=lambda ow: current[ow[0]])[0]  # ties: first in OUTCOMES order
        current[best] -= total
        out.append(best)
    return tuple(out)


def target_outcome(spec: SplitSpec, index: int) -> str:
    """Outcome tuple ``index`` must have (deterministic stratification, pure in the index)."""
    mix = tuple((o, spec.outcome_mix[o]) for o in OUTCOMES if spec.outcome_mix.get(o, 0.0) > 0)
    horizon = (index // 4096 + 1) * 4096
    return _schedule(mix, horizon)[index]


def plan_tuple(spec: SplitSpec, index: int) -> TuplePlan:
    """The scene and target of tuple ``index`` (scenes change every ``tuples_per_scene``)."""
    block = index // spec.tuples_per_scene
    rng = rng_for(spec.version, spec.name, "scene", block)
    family = spec.scene_families[int(rng.integers(len(spec.scene_families)))]
    lo, hi = spec.layout_seeds
    scene_seed = int(rng.integers(lo, hi))
    return TuplePlan(index, f"{spec.dataset_id}/{index:06d}", family, scene_seed, target_outcome(spec, index))
