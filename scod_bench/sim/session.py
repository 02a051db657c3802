"""A simulator session: one ManiSkill environment kept alive across many tuples.

The session is the only object downstream code talks to for simulation: load a
layout (rebuilds the scene only when the layout changes), set a start state,
save/restore it, send commands, let the robot settle and capture the camera.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass

import numpy as np

from scod_bench.core.errors import ConfigError, RendererUnavailable

from .dofs import ACTION_DIM, CONTROL_MODE, DOFS, GRIPPER_INDEX, HELD_DOFS, LAG_ALLOWANCE, DofSpec, gripper_action
from .drive import DirectDrive, UnsupportedController
from .layout import HomeLayout
from .state import Frame, RobotState, StartState, WorldState

SUPPORTED_RESOLUTIONS = (128, 256)
FOV_RANGE_DEG = (20.0, 120.0)
BASE_JOINTS = ("root_x_axis_joint", "root_y_axis_joint", "root_z_rotation_joint")
GRIPPER_LINKS = ("wrist_roll_link", "gripper_link", "l_gripper_finger_link", "r_gripper_finger_link")


def ensure_runtime_dir() -> None:
    """SAPIEN's Vulkan loader wants XDG_RUNTIME_DIR; give it a private one if unset."""
    if not os.environ.get("XDG_RUNTIME_DIR"):
        path = f"/tmp/scod-bench-runtime-{os.getuid()}"
        os.makedirs(path, mode=0o700, exist_ok=True)
        os.environ["XDG_RUNTIME_DIR"] = path


VULKAN_FIX = ("install Mesa lavapipe >= 24.3 (Debian 13: mesa-vulkan-drivers; Debian 12: "
              "mesa-vulkan-drivers from bookworm-backports), or run `make setup`; `scod-bench doctor` checks it")


@functools.lru_cache(maxsize=1)
def check_renderer() -> str:
    """Name of the Vulkan device SAPIEN renders with; raises RendererUnavailable if there is none.

    Asked once per process: after ManiSkill has built an environment, a new
    ``RenderSystem()`` reports the device as ``"cpu"`` instead of its name (seen here),
    which would make a second session's rows differ from the first's."""
    import sapien

    ensure_runtime_dir()
    sapien.render.set_log_level("off")
    try:
        name = sapien.render.RenderSystem().device.name
    except RuntimeError as exc:
        raise RendererUnavailable(f"SAPIEN found no Vulkan device ({exc}); {VULKAN_FIX}") from exc
    finally:
        sapien.render.set_log_level(os.environ.get("MS_RENDERER_LOG_LEVEL", "warn"))
    return name


@dataclass(frozen=True)
class CameraConfig:
    """Head camera: vertical field of view (degrees) and square resolution (pixels)."""

    fov_deg: float = 45.0
    resolution: int = 128

    def validate(self) -> None:
        lo, hi = FOV_RANGE_DEG
        if not (lo <= self.fov_deg <= hi):
            raise ConfigError(f"field of view {self.fov_deg} deg is outside [{lo}, {hi}]; use e.g. 45 or 90")
        if self.resolution not in SUPPORTED_RESOLUTIONS:
            raise ConfigError(
                f"resolution {self.resolution} is not supported; use one of {SUPPORTED_RESOLUTIONS}"
            )


@dataclass(frozen=True)
class BackendConfig:
    """Simulation and render backends. ``physx_cpu``/``cpu`` run anywhere with lavapipe."""

    sim: str = "physx_cpu"
    render: str = "cpu"


@dataclass(frozen=True)
class SettleConfig:
    """Hold still after a sequence until joint and object speeds fall below the thresholds."""

    max_steps: int = 20  # control steps (0.1 s each)
    min_steps: int = 2
    joint_speed: float = 2e-3  # rad/s or m/s
    object_speed: float = 2e-3  # m/s


def _direct_drive(env) -> DirectDrive | None:
    try:
        return DirectDrive(env)
    except UnsupportedController:
        return None


class SimSession:
    """Owns one ``SCODHome-v1`` environment. Not thread-safe; one per process."""

    def __init__(self, layout: HomeLayout, camera: CameraConfig = CameraConfig(),
                 backend: BackendConfig = BackendConfig()):
        camera.validate()
        ensure_runtime_dir()
        self.camera = camera
        self.fov_deg = camera.fov_deg
        """The field of view of the next rebuilt scene (``set_fov``)."""
        self.backend = backend
        self.env = self._make_env(layout)
        self._drive = _direct_drive(self.env)
        self._check_portable()
        self.layout = layout
        self.reconfigure_count = 1
        self._joint_names = [j.name for j in self.robot.get_active_joints()]
        self._joint_index = {n: i for i, n in enumerate(self._joint_names)}
        self._start_targets: dict[str, float] = {}
        self._targets: dict[str, float] = {}
        self._gripper = 0.0
        self._limits = {
            n: (float(lo), float(hi)) for n, (lo, hi) in zip(self._joint_names, self.robot.get_qlimits()[0].cpu().numpy())
        }

    def _make_env(self, layout: HomeLayout):
        import gymnasium as gym

        from . import env as _env  # noqa: F401  (registers the environment)

        self.renderer = check_renderer()
        try:
            env = gym.make(
                _env.ENV_ID, layout=layout, obs_mode="rgb+segmentation", control_mode=CONTROL_MODE,
                sim_backend=self.backend.sim, render_backend=self.backend.render,
                sensor_configs={_env.CAMERA_UID: dict(
                    width=self.camera.resolution, height=self.camera.resolution,
                    fov=math.radians(self.camera.fov_deg))},
            )
        except RuntimeError as exc:  # SAPIEN raises RuntimeError when Vulkan is missing
            msg = str(exc)
            if any(k in msg.lower() for k in ("vulkan", "vk::", "render", "device", "driver")):
                raise RendererUnavailable(f"SAPIEN cannot render ({msg.splitlines()[0]}); {VULKAN_FIX}") from exc
            raise
        return env.unwrapped

    # --- scene ------------------------------------------------------------------

    @property
    def robot(self):
        return self.env.agent.robot

    def set_fov(self, fov_deg: float) -> None:
        """Use this vertical field of view (deg) from the next scene rebuild on (``load(..., fresh=True)``).

        The camera is rebuilt with the scene, so this costs nothing beyond the rebuild that every
        generated tuple does anyway; ``self.camera`` keeps the session's nominal camera."""
        from . import env as _env

        CameraConfig(fov_deg, self.camera.resolution).validate()
        self.env._custom_sensor_configs[_env.CAMERA_UID]["fov"] = math.radians(fov_deg)
        self.fov_deg = fov_deg

    def load(self, layout: HomeLayout, fresh: bool = False) -> None:
        """Make ``layout`` the current scene. Rebuilds it if the layout differs or ``fresh``:
        PhysX keeps contact caches across ``set_state_dict``, so results depend on what ran
        before in the same scene; a rebuilt scene has no history."""
        if layout == self.layout and not fresh:
            return
        self.env.load_layout(layout)
        self._drive = _direct_drive(self.env)
        self._check_portable()
        self.layout = layout
        self.reconfigure_count += 1

    def _check_portable(self) -> None:
        """Refuse a scene whose contacts would depend on the CPU vendor (``assets.NON_PORTABLE_SHAPES``)."""
        from .assets import non_portable_shapes

        bad = non_portable_shapes(self.env.scene)
        if bad:
            raise ConfigError(f"the scene holds collision shapes whose contacts depend on the CPU ({', '.join(bad[:3])}"
                              f"{', ...' if len(bad) > 3 else ''}); build boxes with assets.add_box_collision and "
                              "meshes as convex parts")

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        """Active joint limits (rad or m); unbounded joints have infinite limits."""
        return dict(self._limits)

    def object_actors(self) -> dict:
        return self.env.home["objects"]

    def segmentation_ids(self) -> dict[str, int]:
        """Per-actor segmentation id of each movable object, by object name."""
        return {n: int(a.per_scene_id[0]) for n, a in self.object_actors().items()}

    # --- state -------------------------------------------------------------------

    def set_start(self, start: StartState, settle: SettleConfig = SettleConfig()) -> None:
        """Place robot and objects, zero velocities, and let objects come to rest."""
        import torch

        q = self.robot.get_qpos()[0].cpu().numpy().copy()
        values = dict(start.joints)
        values.update(zip(BASE_JOINTS, start.base))
        for name, v in values.items():
            q[self._joint_names.index(name)] = v
        self.robot.set_qpos(torch.tensor(q, dtype=torch.float32)[None])
        self.robot.set_qvel(torch.zeros((1, len(q))))
        import sapien

        actors = self.object_actors()
        for obj in start.objects:
            actor = actors[obj.name]
            actor.set_pose(sapien.Pose(p=[obj.x, obj.y, obj.z + 0.002],
                                       q=[math.cos(obj.yaw / 2), 0, 0, math.sin(obj.yaw / 2)]))
            actor.set_linear_velocity(torch.zeros((1, 3)))
            actor.set_angular_velocity(torch.zeros((1, 3)))
        self.env.agent.controller.reset()
        self._gripper = float(values.get("l_gripper_finger_joint", 0.0))
        self._start_targets = {n: float(v) for n, v in start.joints.items() if n in HELD_DOFS}
        self._targets = dict(self._start_targets)
        self.settle(settle)

    def save_state(self) -> dict:
        return self.env.get_state_dict()

    def restore_state(self, state: dict) -> None:
        """Restore a state saved right after ``set_start`` and reset the controller and the
        joint targets to that start."""
        self.env.set_state_dict(state)
        self.env.agent.controller.reset()
        self._targets = dict(self._start_targets)

    # --- control -------------------------------------------------------------------

    def action(self, dofs: tuple[DofSpec, ...] = (), deltas: np.ndarray | None = None) -> np.ndarray:
        """The 13-float action for one control step.

        A commanded joint DOF moves its target by its delta, after the target's lead over
        the measured position is clipped to ``LAG_ALLOWANCE`` (rad or m): in free space the
        lead never exceeds the PD tracking lag, so the joint tracks the running sum of the
        commands exactly and the two orders commute; a blocked joint cannot wind its target
        up into the obstacle, so the order of commands matters. Every other arm, head and
        torso joint is held at its start position. ``base_rotation`` is a yaw-rate command
        (0.1 s); the gripper holds its start opening.
        """
        a = np.zeros(ACTION_DIM, dtype=np.float32)
        a[GRIPPER_INDEX] = gripper_action(self._gripper)
        q = self._qpos()
        moves = dict(zip((d.name for d in dofs), deltas if deltas is not None else np.zeros(len(dofs))))
        for name, spec in HELD_DOFS.items():
            if name not in self._targets:
                continue
            qi = float(q[self._joint_index[name]])
            target = self._targets[name]
            if name in moves:  # commanded: drop any backlog beyond the tracking-lag allowance
                target = min(max(target, qi - LAG_ALLOWANCE), qi + LAG_ALLOWANCE) + float(moves[name])
            self._targets[name] = target
            a[spec.index] = float(np.clip((target - qi) / spec.per_unit, -1.0, 1.0))
        if "base_rotation" in moves:
            spec = DOFS["base_rotation"]
            a[spec.index] = float(np.clip(moves["base_rotation"] / spec.per_unit, -1.0, 1.0))
        return a

    def _qpos(self) -> np.ndarray:
        """Active joint positions (n,) float32, in ``robot.get_active_joints()`` order."""
        return self._drive.qpos() if self._drive is not None else self.robot.get_qpos()[0].cpu().numpy()

    def step(self, action: np.ndarray) -> None:
        """One control step (0.1 s) of ``action`` (13,) float32: through ``drive.DirectDrive`` (the same
        drive targets as ManiSkill's controllers, set directly), or ManiSkill's own path where the
        controllers are ones it does not reproduce."""
        if self._drive is not None:
            self._drive.apply(action)
        else:
            self.env.apply_action(action)

    def command(self, dofs: tuple[DofSpec, ...], deltas: np.ndarray) -> None:
        """Hold one command for 0.1 s: ``deltas`` (len(dofs),) joint deltas in rad (or m)."""
        self.step(self.action(dofs, deltas))

    def settle(self, cfg: SettleConfig = SettleConfig(), dofs: tuple[DofSpec, ...] = ()) -> int:
        """Hold still (commanded ``dofs`` where they are, the rest at their start) until
        joint and object speeds drop below the thresholds; returns the steps taken."""
        for step in range(1, cfg.max_steps + 1):
            self.step(self.action(dofs))
            if step >= cfg.min_steps and self._at_rest(cfg):
                return step
        return cfg.max_steps

    def _at_rest(self, cfg: SettleConfig) -> bool:
        """Joint and object speeds below the thresholds (PhysX's own float32 velocities)."""
        if np.abs(self.robot._objs[0].get_qvel()).max() > cfg.joint_speed:
            return False
        for actor in self.object_actors().values():
            if float(np.linalg.norm(actor._bodies[0].linear_velocity)) > cfg.object_speed:
                return False
        return True

    # --- observation -------------------------------------------------------------

    def capture(self) -> Frame:
        data = self.env.capture_camera()
        rgb = data["rgb"].astype(np.uint8)
        seg = data["segmentation"].astype(np.int32)
        return Frame(rgb=np.ascontiguousarray(rgb), seg=np.ascontiguousarray(seg))

    def joint_positions(self) -> dict[str, float]:
        """Every active joint's position (rad or m), base joints included."""
        q = self.robot.get_qpos()[0].cpu().numpy()
        return {n: float(v) for n, v in zip(self._joint_names, q)}

    def world_state(self, settle_steps: int = 0) -> WorldState:
        q = self.robot.get_qpos()[0].cpu().numpy()
        joints = {n: float(v) for n, v in zip(self._joint_names, q) if n not in BASE_JOINTS}
        base = tuple(float(q[self._joint_names.index(n)]) for n in BASE_JOINTS)
        objects = {}
        for name, actor in self.object_actors().items():
            pose = actor.pose
            objects[name] = (tuple(float(v) for v in pose.p[0].cpu().numpy()),
                             tuple(float(v) for v in pose.q[0].cpu().numpy()))
        return WorldState(RobotState(joints, base), objects, settle_steps)  # type: ignore[arg-type]

    def lowest_gripper_point(self) -> float:
        """Lowest z (m) of the wrist, gripper and finger collision shapes, world frame."""
        links = [link for link in self.robot.get_links() if link.name in GRIPPER_LINKS]
        return float(min(link._objs[0].compute_global_aabb_tight()[0][2] for link in links))

    def close(self) -> None:
        self.env.close()
