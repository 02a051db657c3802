"""Versioned split specs (``splits/<version>/<name>.json``) and the per-index plan.

A spec names everything that shapes a split; tuple *i* of a split is a pure
function of (version, split name, i): its scene, its target outcome and the
seeds of its attempts all derive from those three values (``plan_tuple``).
No simulator import.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .catalogue import load_catalogue
from .errors import ConfigError
from .seeding import derive_seed, rng_for
from .tuples import OUTCOMES

KINDS = ("procedural", "sc-experiment")


def splits_dir() -> Path:
    """Where split specs live: ``$SCOD_SPLITS_DIR``, else the repository's ``splits/`` (source checkout or
    editable install), else the copy shipped in the wheel (``scod_bench/split_specs``)."""
    env = os.environ.get("SCOD_SPLITS_DIR")
    if env:
        return Path(env)
    repo = Path(__file__).resolve().parents[1] / "splits"
    return repo if repo.is_dir() else Path(__file__).resolve().parent / "split_specs"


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

    def size(self, size: str | int) -> int:
        """Number of tuples for ``size`` ("mini", "full" or an integer)."""
        if isinstance(size, int) or str(size).isdigit():
            n = int(size)
            if n <= 0:
                raise ConfigError(f"--size must be positive, got {n}")
            return n
        if size not in self.sizes:
            raise ConfigError(f"unknown size '{size}' for split {self.name}; use one of {sorted(self.sizes)} or a number")
        return self.sizes[size]

    @property
    def dataset_id(self) -> str:
        return f"{self.version}/{self.name}"


def list_splits(version: str = "v1") -> list[str]:
    d = splits_dir() / version
    return sorted(p.stem for p in d.glob("*.json")) if d.is_dir() else []


def load_spec(name: str, version: str = "v1") -> SplitSpec:
    """Load and validate ``splits/<version>/<name>.json``."""
    path = splits_dir() / version / f"{name}.json"
    if not path.exists():
        known = ", ".join(list_splits(version)) or "none"
        raise ConfigError(f"unknown split '{name}' in version '{version}' (known: {known})")
    d = json.loads(path.read_text())
    spec = SplitSpec(
        name=d["name"], version=d["version"], kind=d["kind"], generator_version=d["generator_version"],
        scene_families=tuple(d["scene_families"]), palettes=tuple(d["palettes"]),
        layout_seeds=(int(d["layout_seeds"][0]), int(d["layout_seeds"][1])), object_set=d["object_set"],
        fov_deg=float(d["fov_deg"]), resolution=int(d["resolution"]), dofs=tuple(d["dofs"]),
        sizes={k: int(v) for k, v in d["sizes"].items()}, outcome_mix={k: float(v) for k, v in d["outcome_mix"].items()},
        exclude_ambiguous=bool(d["exclude_ambiguous"]), tuples_per_scene=int(d["tuples_per_scene"]),
        shard_size=int(d["shard_size"]), max_attempts=int(d["max_attempts"]),
    )
    _validate(spec, path)
    return spec


def _validate(spec: SplitSpec, path: Path) -> None:
    if spec.name != path.stem or spec.version != path.parent.name:
        raise ConfigError(f"{path}: name/version fields do not match the file's place")
    if spec.kind not in KINDS:
        raise ConfigError(f"{path}: kind must be one of {KINDS}")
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
