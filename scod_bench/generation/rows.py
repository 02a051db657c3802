"""Row *i* of a split: tuple *i* made in this process's simulator session, as its Parquet row.

Both engines make rows here: the local process pool (``generate``) and Ray tasks (``ray_engine``). Tuple *i*
is a pure function of (version, split, i) (``splits.plan_tuple``); attempts are drawn until one has the
target outcome (and is unambiguous where the spec excludes ambiguous tuples).
"""

from __future__ import annotations

import gc
from dataclasses import replace
from pathlib import Path

from scod_bench.core.errors import SamplingError
from scod_bench.core.tuples import SCTuple

from .splits import SplitSpec, TuplePlan, plan_tuple


def generate_tuple(session, spec: SplitSpec, plan: TuplePlan, record: bool = False) -> SCTuple:
    """Tuple ``plan.index`` of ``spec`` in an open session whose camera matches the spec."""
    from scod_bench.core.seeding import rng_for
    from scod_bench.sim.layout import SceneConfig, build_layout
    from scod_bench.sim.randomize import randomize_layout
    from scod_bench.sim.session import CameraConfig
    from scod_bench.sim.start import StartConfig

    from .experiment import ActionConfig, ExperimentConfig, Want, run_sc_experiment
    from .procedural import run_procedural_tuple

    scene = SceneConfig(plan.family, plan.scene_seed, spec.palettes, spec.object_set)
    layout = build_layout(scene)
    camera, start = CameraConfig(spec.fov_deg, spec.resolution), StartConfig()
    if spec.randomization is not None:  # the look of tuple i: its own stream, drawn from (version, split, i)
        rng = rng_for("randomize", spec.data_version, spec.name, plan.index)
        layout, look = randomize_layout(layout, spec.randomization, rng)
        camera = CameraConfig(round(look.fov_deg, 3), spec.resolution)
        start = replace(start, head_pan=(look.head_pan, look.head_pan),
                        head_tilt=tuple(v + look.head_tilt_offset for v in start.head_tilt))
        session.set_fov(camera.fov_deg)
    session.load(layout, fresh=True)  # no physics history: tuple i depends on (version, split, i) only
    cfg = ExperimentConfig(scene=scene, camera=camera, actions=ActionConfig(dofs=spec.dofs), start=start)
    want = Want(plan.target, unambiguous=spec.exclude_ambiguous)
    for attempt in range(spec.max_attempts):
        seed = plan.attempt_seed(spec, attempt)
        try:
            if spec.kind == "procedural":
                t = run_procedural_tuple(session, layout, seed, cfg, outcome=plan.target, drift=spec.base_drift,
                                         blocked=spec.blocked_change, nudge=spec.object_nudge)
            else:
                t = run_sc_experiment(session, layout, seed, cfg, record=record, want=want)
        except SamplingError:
            continue
        if t.outcome == plan.target and not (spec.exclude_ambiguous and t.ambiguous):
            t.meta.update(id=plan.tuple_id, attempt=attempt, split=spec.name, version=spec.data_version)
            return t
    raise SamplingError(f"{plan.tuple_id}: no '{plan.target}' tuple in {spec.max_attempts} attempts "
                        f"(scene {plan.family}/{plan.scene_seed})")


_SESSION = None


def _session_for(spec: SplitSpec):
    """The process's simulator session (one per worker, reused for every tuple of splits with
    the same camera; a split with another field of view or resolution gets a new one)."""
    global _SESSION
    from scod_bench.sim.session import CameraConfig

    camera = CameraConfig(spec.fov_deg, spec.resolution)
    if _SESSION is not None and spec.randomization is None and _SESSION.fov_deg != spec.fov_deg:
        _SESSION.set_fov(spec.fov_deg)  # after a randomized split in the same process
    if _SESSION is not None and _SESSION.camera != camera:  # another split in the same process
        _SESSION.close()
        _SESSION = None
    if _SESSION is None:
        from scod_bench.sim.layout import SceneConfig, build_layout
        from scod_bench.sim.session import SimSession

        first = plan_tuple(spec, 0)
        layout = build_layout(SceneConfig(first.family, first.scene_seed, spec.palettes, spec.object_set))
        _SESSION = SimSession(layout, camera)
        # ManiSkill runs gc.collect() on every scene rebuild (once per tuple); traversing
        # torch's and SAPIEN's long-lived objects each time cost ~0.25 s. Freezing them once
        # leaves per-scene garbage collectable and does not touch the simulation.
        gc.freeze()
    return _SESSION


def make_row(spec: SplitSpec, index: int, mcap_dir: Path | None = None) -> dict:
    """Row ``index`` of ``spec`` as written to Parquet (PNG bytes included); with ``mcap_dir``
    an SC-experiment's MCAP log is written there as ``<index, 6 digits>.mcap``."""
    from .dataset_writer import row_from_tuple

    record = mcap_dir is not None and spec.kind == "sc-experiment"
    t = generate_tuple(_session_for(spec), spec, plan_tuple(spec, index), record=record)
    if record:
        from .mcap_log import write_experiment_mcap

        write_experiment_mcap(t, Path(mcap_dir) / f"{index:06d}.mcap")
    return row_from_tuple(t)
