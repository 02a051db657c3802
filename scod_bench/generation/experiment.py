"""The SC-experiment: one action sequence played in two orders from one saved start.

From a saved start state: play sequence A, settle, capture; restore the same
state (and reset the PD controller), play B = A[permutation], settle, capture;
then label from simulator state (``label.py``). Every random choice flows from
one integer seed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from scod_bench.core.errors import ConfigError, OutcomeRejected, SamplingError
from scod_bench.core.jsonable import to_jsonable
from scod_bench.core.seeding import rng_for
from scod_bench.core.tuples import SCTuple
from scod_bench.core.versions import software_versions
from scod_bench.sim.dofs import CONTROL_DT, DEFAULT_DOFS, DofSpec, resolve_dofs
from scod_bench.sim.layout import HomeLayout, SceneConfig
from scod_bench.sim.session import CameraConfig, SettleConfig, SimSession
from scod_bench.sim.start import StartConfig, sample_start
from scod_bench.sim.state import StartState

from .label import LabelConfig, StateVerdict, label_outcome, state_verdict

GENERATOR_VERSION = "1.2.0"
MAX_START_ATTEMPTS = 5


@dataclass(frozen=True)
class ActionConfig:
    """Random (sign, amplitude) delta commands, as in the paper (Sec. 3.3)."""

    dofs: tuple[str, ...] = DEFAULT_DOFS
    """DOF names (``sim/dofs.py``); default: the arm DOF closest to the body."""
    length: int = 20
    """Commands per sequence."""
    amplitude: tuple[float, float] = (0.02, 0.07)
    """|delta| per command, rad (m for the torso)."""
    limit_margin: float = 0.05
    """Partial sums must stay this far inside the joint limits, in both orders."""
    max_resample: int = 200


@dataclass(frozen=True)
class ExperimentConfig:
    scene: SceneConfig = SceneConfig()
    camera: CameraConfig = CameraConfig()
    actions: ActionConfig = ActionConfig()
    start: StartConfig = StartConfig()
    settle: SettleConfig = SettleConfig()
    label: LabelConfig = LabelConfig()


@dataclass(frozen=True)
class Want:
    """The outcome a stratified split needs from an attempt."""

    outcome: str
    unambiguous: bool = False
    """Reject attempts whose states alone make the tuple ambiguous."""

    def check(self, verdict: StateVerdict) -> None:
        """Raise ``OutcomeRejected`` if ``verdict`` rules this want out."""
        if self.outcome not in verdict.possible:
            raise OutcomeRejected(f"states allow only {sorted(verdict.possible)}, not '{self.outcome}'")
        if self.unambiguous and verdict.robot_ambiguous:
            raise OutcomeRejected("robot difference in the ambiguity band")


def violates_limits(start: np.ndarray, sequence: np.ndarray, limits: np.ndarray, margin: float) -> bool:
    """True if any partial sum ``start + cumsum(sequence)`` leaves ``limits`` shrunk by ``margin``.

    start: (D,), sequence: (L, D) deltas, limits: (D, 2) [lo, hi] (infinite = unbounded).
    """
    path = start[None, :] + np.cumsum(sequence, axis=0)
    lo, hi = limits[:, 0] + margin, limits[:, 1] - margin
    return bool(np.any(path < lo) or np.any(path > hi))


def sample_actions(rng: np.random.Generator, cfg: ActionConfig, start: np.ndarray,
                   limits: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Sequence A (L, D) and a non-identity permutation (L,) whose both orders respect the limits.

    Returns (actions, permutation, rejected) where ``rejected`` counts resampled draws.
    """
    d = len(start)
    for attempt in range(cfg.max_resample):
        signs = rng.choice([-1.0, 1.0], size=(cfg.length, d))
        amps = rng.uniform(cfg.amplitude[0], cfg.amplitude[1], size=(cfg.length, d))
        actions = signs * amps
        perm = rng.permutation(cfg.length)
        while np.array_equal(perm, np.arange(cfg.length)):
            perm = rng.permutation(cfg.length)
        if violates_limits(start, actions, limits, cfg.limit_margin):
            continue
        if violates_limits(start, actions[perm], limits, cfg.limit_margin):
            continue
        return actions, perm, attempt
    raise SamplingError(
        f"no action sequence within the joint limits after {cfg.max_resample} draws; "
        "reduce ActionConfig.amplitude or length, or start further from the limits"
    )


def play(session: SimSession, dofs: tuple[DofSpec, ...], sequence: np.ndarray, settle: SettleConfig,
         trace: list | None = None) -> int:
    """Send each command for 0.1 s, then hold still until settled; returns settle steps.

    ``trace`` (optional) receives (time s, {joint: position}) after every command and once
    more after settling.
    """
    for k, deltas in enumerate(sequence):
        session.command(dofs, deltas)
        if trace is not None:
            trace.append((round((k + 1) * CONTROL_DT, 6), session.joint_positions()))
    steps = session.settle(settle, dofs)
    if trace is not None:
        trace.append((round((len(sequence) + steps) * CONTROL_DT, 6), session.joint_positions()))
    return steps


def _start_meta(start: StartState) -> dict[str, Any]:
    return {
        "situation": start.situation, "base": [round(v, 6) for v in start.base],
        "joints": {k: round(v, 6) for k, v in start.joints.items()}, **start.info,
    }


def scene_meta(layout: HomeLayout) -> dict[str, Any]:
    return {
        "scene_family": layout.config.family, "scene_seed": layout.config.scene_seed,
        "palette": layout.palette, "object_set": layout.config.object_set,
        "object_ids": sorted({o.family_id for o in layout.objects}),
    }


def run_sc_experiment(session: SimSession, layout: HomeLayout, seed: int,
                      cfg: ExperimentConfig = ExperimentConfig(), situation: str | None = None,
                      start: StartState | None = None,
                      sequence: tuple[np.ndarray, np.ndarray] | None = None, record: bool = False,
                      want: Want | None = None) -> SCTuple:
    """One labelled SC-experiment in ``layout`` (already loaded or loaded here) from ``seed``.

    ``start`` and ``sequence`` = (actions (L, D) rad, permutation (L,)) override the sampled
    ones (scripted experiments); both are recorded in the metadata either way. ``record``
    keeps the joint trajectories of both rollouts in ``SCTuple.traces``. PhysX keeps
    contact caches across state restores, so the result is a pure function of the seed only
    in a freshly built scene: call ``session.load(layout, fresh=True)`` first (``generate`` does).
    ``want`` (stratified generation) raises ``OutcomeRejected`` as soon as the two world
    states rule its outcome out, skipping the second render; rendering does not touch the
    physics, so accepted tuples are byte-identical with or without it.
    """
    session.load(layout)
    rng = rng_for("sc-experiment", seed)
    dofs = resolve_dofs(cfg.actions.dofs)
    given_start = start
    limits = session.joint_limits()
    lim = np.array([limits[d.joint] for d in dofs], float)
    for start_attempt in range(MAX_START_ATTEMPTS):
        start = given_start or sample_start(rng, layout, cfg.start, situation)
        session.set_start(start, cfg.settle)
        saved = session.save_state()
        q0 = session.world_state()
        base_joints = {"root_z_rotation_joint": q0.robot.base[2]}
        start_q = np.array([base_joints.get(d.joint, q0.robot.joints.get(d.joint, 0.0)) for d in dofs])
        if sequence is not None:
            break
        try:
            actions, perm, rejected = sample_actions(rng, cfg.actions, start_q, lim)
            break
        except SamplingError:
            # the settled start sits too close to a joint limit (e.g. the arm was pushed
            # at placement): draw another start, deterministically from the same rng
            if given_start is not None or start_attempt == MAX_START_ATTEMPTS - 1:
                raise
    if sequence is not None:
        actions, perm, rejected = np.asarray(sequence[0], float), np.asarray(sequence[1], int), 0
        if actions.shape != (len(perm), len(dofs)) or sorted(perm.tolist()) != list(range(len(perm))):
            raise ConfigError("sequence must be (actions of shape (L, n_dofs), a permutation of range(L))")

    traces: tuple[list, list] | None = ([], []) if record else None
    steps1 = play(session, dofs, actions, cfg.settle, traces[0] if traces else None)
    state1, frame1 = session.world_state(steps1), session.capture()
    session.restore_state(saved)
    steps2 = play(session, dofs, actions[perm], cfg.settle, traces[1] if traces else None)
    state2 = session.world_state(steps2)
    if want is not None:
        want.check(state_verdict(state1, state2, cfg.label))
    frame2 = session.capture()

    lab = label_outcome(state1, state2, frame1, frame2, session.segmentation_ids(), cfg.label)
    meta = {
        "kind": "sc-experiment", "seed": int(seed), "outcome": lab.outcome,
        "ambiguous": lab.ambiguous, "ambiguous_reasons": lab.reasons,
        **scene_meta(layout),
        "fov_deg": cfg.camera.fov_deg, "resolution": cfg.camera.resolution,
        "dofs": list(cfg.actions.dofs), "action_length": cfg.actions.length,
        "actions": np.round(actions, 6).tolist(), "permutation": perm.tolist(),
        "rejected_sequences": rejected, "rejected_starts": start_attempt, "start_pose": _start_meta(start),
        "diagnostics": lab.diagnostics, "generator_version": GENERATOR_VERSION,
        "config": _config_meta(cfg), "software": software_versions(), "renderer": session.renderer,
    }
    return SCTuple(frame1.rgb, frame2.rgb, lab.mask1, lab.mask2, lab.outcome, meta, seg=(frame1.seg, frame2.seg),
                   traces=traces)


def _config_meta(cfg: ExperimentConfig) -> dict[str, Any]:
    d = asdict(cfg)
    d.pop("scene", None)
    d.pop("camera", None)
    return to_jsonable(d)


__all__ = ["ActionConfig", "ExperimentConfig", "GENERATOR_VERSION", "Want", "play",
           "run_sc_experiment", "sample_actions", "violates_limits"]
