"""Deterministic, sharded, resumable split generation (``scod-bench generate``).

Tuple *i* of a split is a pure function of (version, split, i) (``splits.plan_tuple``):
its scene, its target outcome and the seeds of its attempts. Attempts are drawn
until one has the target outcome (and is unambiguous where the spec excludes
ambiguous tuples): stratification by rejection, deterministic in the index.
Shard *j* holds indices [j*S, (j+1)*S); a shard file exists only once complete,
so a killed run resumes by regenerating the missing shards.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import sys
from dataclasses import dataclass
from pathlib import Path

from .errors import SamplingError, ScodError
from .splits import SplitSpec, TuplePlan, plan_tuple
from .tuples import SCTuple


@dataclass(frozen=True)
class GenerateRequest:
    spec: SplitSpec
    size_name: str
    n_tuples: int
    out: Path
    workers: int = 1
    shard: tuple[int, int] = (0, 1)  # (I, N): this run makes shards j with j % N == I
    shard_size: int | None = None  # overrides the spec (changes the file layout)

    @property
    def rows_per_shard(self) -> int:
        return self.shard_size or self.spec.shard_size

    @property
    def n_shards(self) -> int:
        return math.ceil(self.n_tuples / self.rows_per_shard)


def generate_tuple(session, spec: SplitSpec, plan: TuplePlan) -> SCTuple:
    """Tuple ``plan.index`` of ``spec`` in an open session whose camera matches the spec."""
    from .experiment import ActionConfig, ExperimentConfig, run_sc_experiment
    from .procedural import run_procedural_tuple
    from .sim.layout import SceneConfig, build_layout
    from .sim.session import CameraConfig

    scene = SceneConfig(plan.family, plan.scene_seed, spec.palettes, spec.object_set)
    layout = build_layout(scene)
    session.load(layout, fresh=True)  # no physics history: tuple i depends on (version, split, i) only
    cfg = ExperimentConfig(scene=scene, camera=CameraConfig(spec.fov_deg, spec.resolution),
                           actions=ActionConfig(dofs=spec.dofs))
    for attempt in range(spec.max_attempts):
        seed = plan.attempt_seed(spec, attempt)
        try:
            if spec.kind == "procedural":
                t = run_procedural_tuple(session, layout, seed, cfg, outcome=plan.target)
            else:
                t = run_sc_experiment(session, layout, seed, cfg)
        except SamplingError:
            continue
        if t.outcome == plan.target and not (spec.exclude_ambiguous and t.ambiguous):
            t.meta.update(id=plan.tuple_id, attempt=attempt, split=spec.name, version=spec.version)
            return t
    raise SamplingError(f"{plan.tuple_id}: no '{plan.target}' tuple in {spec.max_attempts} attempts "
                        f"(scene {plan.family}/{plan.scene_seed})")


# --- workers -------------------------------------------------------------------------

_SESSION = None
_TICKS = None


def _session_for(spec: SplitSpec):
    global _SESSION
    if _SESSION is None:
        from .sim.layout import SceneConfig, build_layout
        from .sim.session import CameraConfig, SimSession

        first = plan_tuple(spec, 0)
        layout = build_layout(SceneConfig(first.family, first.scene_seed, spec.palettes, spec.object_set))
        _SESSION = SimSession(layout, CameraConfig(spec.fov_deg, spec.resolution))
    return _SESSION


def _init_worker(ticks) -> None:
    global _TICKS
    _TICKS = ticks


def make_shard(req: GenerateRequest, j: int) -> tuple[int, str, dict]:
    """Generate and write shard ``j``; returns (j, path, software/renderer info)."""
    from .dataset_writer import row_from_tuple, shard_name, write_shard

    session = _session_for(req.spec)
    lo, hi = j * req.rows_per_shard, min((j + 1) * req.rows_per_shard, req.n_tuples)
    rows, info = [], {}
    for i in range(lo, hi):
        t = generate_tuple(session, req.spec, plan_tuple(req.spec, i))
        rows.append(row_from_tuple(t))
        info = {"software": t.meta.get("software", {}), "renderer": t.meta.get("renderer")}
        if _TICKS is not None:
            _TICKS.put(1)
    path = req.out / "data" / shard_name(req.spec.name, j, req.n_shards)
    write_shard(rows, path)
    return j, str(path), info


def _make_shard_task(args):
    return make_shard(*args)


def pending_shards(req: GenerateRequest) -> list[int]:
    from .dataset_writer import shard_name

    i, n = req.shard
    mine = [j for j in range(req.n_shards) if j % n == i]
    return [j for j in mine if not (req.out / "data" / shard_name(req.spec.name, j, req.n_shards)).exists()]


def _check_layout(req: GenerateRequest) -> None:
    """Refuse to mix shard layouts (another size or shard size) in one directory."""
    from .dataset_writer import shard_name

    data = req.out / "data"
    if not data.is_dir():
        return
    expected = {shard_name(req.spec.name, j, req.n_shards) for j in range(req.n_shards)}
    foreign = [p.name for p in data.glob("*.parquet") if p.name not in expected]
    if foreign:
        raise ScodError(f"{req.out} holds shards of another size or split ({foreign[0]}); use another --out")


def generate_split(req: GenerateRequest, progress: bool = True) -> dict:
    """Generate the missing shards of ``req``; write manifest and card once all exist."""
    from tqdm import tqdm

    i, n = req.shard
    if not (0 <= i < n):
        raise ScodError(f"--shard {i}/{n}: need 0 <= I < N")
    if req.workers < 1:
        raise ScodError("--workers must be >= 1")
    _check_layout(req)
    todo = pending_shards(req)
    n_rows = sum(min((j + 1) * req.rows_per_shard, req.n_tuples) - j * req.rows_per_shard for j in todo)
    bar = tqdm(total=n_rows, unit="tuple", desc=f"{req.spec.dataset_id}", disable=not progress, file=sys.stderr)
    info: dict = {}
    if req.workers == 1 or len(todo) <= 1:
        ticks = _BarTicks(bar)
        _init_worker(ticks)
        try:
            for j in todo:
                info = make_shard(req, j)[2] or info
        finally:
            _init_worker(None)
    else:
        ctx = mp.get_context("spawn")
        queue = ctx.Manager().Queue()
        with ctx.Pool(req.workers, initializer=_init_worker, initargs=(queue,)) as pool:
            results = pool.imap_unordered(_make_shard_task, [(req, j) for j in todo])
            done = 0
            while done < len(todo):
                while not queue.empty():
                    bar.update(queue.get())
                try:
                    info = results.next(timeout=0.5)[2] or info
                    done += 1
                except mp.TimeoutError:
                    continue
            while not queue.empty():
                bar.update(queue.get())
    bar.close()
    return finalize(req, info)


class _BarTicks:
    def __init__(self, bar):
        self.bar = bar

    def put(self, k: int) -> None:
        self.bar.update(k)


def finalize(req: GenerateRequest, info: dict) -> dict:
    """Manifest + card if every shard of the split exists; else report what is missing."""
    from .dataset_writer import outcome_counts, shard_name, write_card, write_manifest

    files = [req.out / "data" / shard_name(req.spec.name, j, req.n_shards) for j in range(req.n_shards)]
    missing = [p.name for p in files if not p.exists()]
    if missing:
        return {"complete": False, "missing": missing}
    if not info:
        info = _info_from_shard(files[0])
    from .doctor import mesa_version

    renderer = {"device": info.get("renderer"), "mesa": mesa_version()}
    write_manifest(req.out, req.spec, req.size_name, req.n_tuples, files, renderer, info.get("software", {}))
    write_card(req.out, req.spec, req.n_tuples, outcome_counts(files))
    return {"complete": True, "files": [str(p) for p in files]}


def _info_from_shard(path: Path) -> dict:
    import json

    import pyarrow.parquet as pq

    sw = json.loads(pq.read_table(str(path), columns=["software"]).column("software")[0].as_py())
    return {"software": {k: v for k, v in sw.items() if k != "renderer"}, "renderer": sw.get("renderer")}
