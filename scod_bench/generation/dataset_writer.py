"""The writer of a split directory: Hugging Face ``datasets`` Parquet shards, manifest and dataset card
(no simulator import). The layout and file names are ``data/split_format.py``'s; every file is written to
a temporary name and renamed when complete.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from pathlib import Path
from typing import Any

from scod_bench.core.atomic import write_atomic
from scod_bench.core.png import encode_png
from scod_bench.core.tuples import OUTCOMES, SCTuple
from scod_bench.data.manifest import sha256_of
from scod_bench.data.split_format import CARD, MANIFEST, read_shard, shard_rows

COLUMNS_DOC = {
    "id": "string, globally unique: <version>/<split>/<index, 6 digits>",
    "obs1": "Image (PNG), H x W x 3 uint8 RGB: final head-camera image after sequence A",
    "obs2": "Image (PNG), H x W x 3 uint8 RGB: final image after sequence B (a permutation of A)",
    "mask1": "Image (1-bit PNG), H x W, 1 = differs in obs1 (all 0 identical, all 1 different)",
    "mask2": "Image (1-bit PNG), H x W, 1 = differs in obs2",
    "outcome": "ClassLabel: 0 identical, 1 different, 2 moved",
    "ambiguous": "bool: a tolerance or pixel check disagreed (test splits exclude these)",
    "kind": "string: sc-experiment | procedural",
    "scene_family": "string: scene family id (catalogue)",
    "scene_seed": "int64: layout seed within the family",
    "palette": "string: palette id",
    "object_set": "string: object set id",
    "object_ids": "list of string: object family ids present in the scene",
    "fov_deg": "float32: vertical field of view, degrees",
    "resolution": "int32: image side, pixels",
    "seed": "int64: seed of the accepted attempt (start pose, actions, permutation)",
    "attempt": "int32: index of the accepted attempt (rejection stratification)",
    "dofs": "list of string: commanded DOFs",
    "actions": "list of list of float32: sequence A, (L, n_dofs) joint deltas, rad",
    "permutation": "list of int32: B = A[permutation] (empty for procedural tuples)",
    "start_pose": "string (JSON): situation, base x/y (m) and yaw (rad), joint positions (rad, m)",
    "diagnostics": "string (JSON): max joint difference, per-object displacement, pixel counts...",
    "generator_version": "string",
    "software": "string (JSON): package versions and renderer",
}


def features():
    import datasets

    v = datasets.Value
    return datasets.Features({
        "id": v("string"), "obs1": datasets.Image(), "obs2": datasets.Image(),
        "mask1": datasets.Image(), "mask2": datasets.Image(),
        "outcome": datasets.ClassLabel(names=list(OUTCOMES)), "ambiguous": v("bool"), "kind": v("string"),
        "scene_family": v("string"), "scene_seed": v("int64"), "palette": v("string"), "object_set": v("string"),
        "object_ids": datasets.Sequence(v("string")), "fov_deg": v("float32"), "resolution": v("int32"),
        "seed": v("int64"), "attempt": v("int32"), "dofs": datasets.Sequence(v("string")),
        "actions": datasets.Sequence(datasets.Sequence(v("float32"))), "permutation": datasets.Sequence(v("int32")),
        "start_pose": v("string"), "diagnostics": v("string"), "generator_version": v("string"),
        "software": v("string"),
    })


def row_from_tuple(t: SCTuple) -> dict[str, Any]:
    m = t.meta
    software = dict(m.get("software", {}), renderer=m.get("renderer"))
    return {
        "id": m["id"], "obs1": {"bytes": encode_png(t.obs1), "path": None}, "obs2": {"bytes": encode_png(t.obs2), "path": None},
        "mask1": {"bytes": encode_png(t.mask1, True), "path": None}, "mask2": {"bytes": encode_png(t.mask2, True), "path": None},
        "outcome": OUTCOMES.index(t.outcome), "ambiguous": bool(m.get("ambiguous", False)), "kind": m["kind"],
        "scene_family": m["scene_family"], "scene_seed": int(m["scene_seed"]), "palette": m["palette"],
        "object_set": m["object_set"], "object_ids": list(m["object_ids"]), "fov_deg": float(m["fov_deg"]),
        "resolution": int(m["resolution"]), "seed": int(m["seed"]), "attempt": int(m.get("attempt", 0)),
        "dofs": list(m.get("dofs", [])), "actions": m.get("actions", []), "permutation": m.get("permutation", []),
        "start_pose": json.dumps(m.get("start_pose", {}), sort_keys=True),
        "diagnostics": json.dumps(m.get("diagnostics", {}), sort_keys=True),
        "generator_version": m["generator_version"], "software": json.dumps(software, sort_keys=True),
    }


def write_shard(rows: list[dict[str, Any]], path: Path) -> Path:
    """Write rows to ``path`` (Parquet through ``datasets``), atomically."""
    import datasets

    datasets.disable_progress_bars()
    path.parent.mkdir(parents=True, exist_ok=True)
    feats = features()
    ds = datasets.Dataset.from_dict({k: [r[k] for r in rows] for k in feats}, features=feats)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        ds.to_parquet(str(tmp))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def parquet_rows(path: Path) -> int:
    return shard_rows(path)


def outcome_counts(paths: list[Path]) -> dict[str, int]:
    counts = {o: 0 for o in OUTCOMES}
    for p in paths:
        col = read_shard(p, ["outcome"]).column("outcome").to_pylist()
        for v in col:
            counts[OUTCOMES[v]] += 1
    return counts


def write_manifest(out: Path, spec, size_name: str, n_tuples: int, files: list[Path], counts: dict[str, int],
                   renderer: dict[str, Any], software: dict[str, Any],
                   engine: dict[str, Any] | None = None) -> Path:
    """``manifest.json`` for a complete split directory; ``engine`` records what generated it
    (``{"name": "local" | "ray", "workers": N}``), informational like ``created``."""
    entries = [{"path": str(p.relative_to(out)), "bytes": p.stat().st_size, "sha256": sha256_of(p),
                "num_rows": parquet_rows(p)} for p in files]
    manifest = {
        "dataset": "scod-bench", "version": spec.data_version, "split": spec.name, "kind": spec.kind,
        "size": n_tuples, "size_name": size_name, "files": entries, "outcome_counts": counts,
        "generator_version": spec.generator_version, "software": software, "renderer": renderer,
        "source": "generated", "engine": engine or {"name": "local"}, "created": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
    }
    path = out / MANIFEST
    write_atomic(path, json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return path


def hf_split_name(split: str) -> str:
    """Hugging Face split names allow only word characters: ``test-id`` -> ``test_id``."""
    return split.replace("-", "_")


def write_card(out: Path, spec, n_tuples: int, counts: dict[str, int]) -> Path:
    """``README.md`` dataset card whose YAML ``configs`` make ``load_dataset(DIR)`` work."""
    cols = "\n".join(f"| `{k}` | {v} |" for k, v in COLUMNS_DOC.items())
    text = f"""---
configs:
- config_name: default
  data_files:
  - split: {hf_split_name(spec.name)}
    path: data/{spec.name}-*.parquet
license: mit
task_categories:
- image-segmentation
pretty_name: scod-bench {spec.data_version} {spec.name}
---

# scod-bench {spec.data_version} / {spec.name}

{spec.kind} tuples for sensory-commutativity object discovery, generated by
scod-bench {spec.generator_version} with SAPIEN + ManiSkill3 (Fetch, head camera,
{spec.resolution}x{spec.resolution}, {spec.fov_deg:g} deg vertical field of view). Scene families:
{", ".join(spec.scene_families)}; palettes: {", ".join(spec.palettes)}; object set: {spec.object_set};
layout seeds [{spec.layout_seeds[0]}, {spec.layout_seeds[1]}).

Tuples: {n_tuples} ({", ".join(f"{k}: {v}" for k, v in counts.items())}).

Load with `datasets.load_dataset("<this directory>", split="{hf_split_name(spec.name)}")` or
`datasets.load_dataset("parquet", data_files="<this directory>/data/*.parquet")`. The first form
caches by directory *name*: after regenerating a split into a directory of the same name, pass
`download_mode="force_redownload"` or `datasets` may return the old rows.

| column | shape, dtype, unit |
|---|---|
{cols}
"""
    path = out / CARD
    write_atomic(path, text)
    return path
