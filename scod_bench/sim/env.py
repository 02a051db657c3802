"""The ManiSkill3 environment: ManiSkill's Fetch in a procedural home.

``SCODHome-v1`` builds a :class:`~scod_bench.sim.layout.HomeLayout` passed at
construction or through ``reset(options={"reconfigure": True, "layout": L})``.
Control runs at 10 Hz (each action is held 0.1 s, as in the paper) with
100 Hz physics. The only sensor is Fetch's head camera.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
import sapien
import torch
from mani_skill.agents.registration import register_agent
from mani_skill.agents.robots.fetch import FETCH_WHEELS_COLLISION_BIT, Fetch
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.utils.registration import register_env
from mani_skill.utils.structs.types import SceneConfig as PhysxSceneConfig
from mani_skill.utils.structs.types import SimConfig

from scod_bench.catalogue import load_catalogue

from .assets import build_home, build_lighting, ephemeral_textures
from .layout import HomeLayout, SceneConfig, build_layout
from .randomize import RANDOMIZED

ENV_ID = "SCODHome-v1"
AGENT_UID = "fetch_scod"
CAMERA_UID = "fetch_head"
SIM_FREQ = 100
CONTROL_FREQ = 10
ARM_STIFFNESS = 1e4  # N m / rad (ManiSkill's Fetch: 1e3)
ARM_DAMPING = 2e2  # N m s / rad (ManiSkill's Fetch: 1e2)
BASE_DAMPING = 1e5  # N s / m and N m s / rad on the base's x, y, yaw joints (ManiSkill's Fetch: 1e3)
BASE_FORCE_LIMIT = 1e5  # N, N m (ManiSkill's Fetch: 500)
"""The base holds its place as a braked base does. Its drive is velocity-only (target 0 while it is not
commanded): nothing but damping resists a push. With ManiSkill's 1e3 / 500 N on a floor plane, an arm
pressing an immovable object pushed the base away instead of stopping (blocked experiments of v1 test-id,
generator 1.1.0: base 31 mm / 24 mrad apart, arm within 0.8 mrad, medians of 667; the scripted wall of
tests/test_sc_experiment.py: 80 mm). At 1e5 the arm is blocked and the base moves about a millimetre
(scripted wall: 1.5 mm, 0.31 rad of arm; at 1e4: 9 mm)."""


@register_agent(override=True)
class FetchHeadCamera(Fetch):
    """ManiSkill's Fetch with only its head camera (the hand camera is not rendered)."""

    uid = AGENT_UID

    @property
    def _controller_configs(self):
        """ManiSkill's configs with a stiffer arm drive (PD tracking lag is D/K x speed, so K = 1e4,
        D = 2e2 keeps it at 0.02 rad at 1 rad/s, below the session's target lead) and a base that holds
        its place (``BASE_DAMPING``, ``BASE_FORCE_LIMIT``)."""
        configs = super()._controller_configs
        for mode in configs.values():
            arm = mode["arm"]
            if hasattr(arm, "stiffness") and not isinstance(arm.stiffness, (list, tuple)):
                arm.stiffness, arm.damping = ARM_STIFFNESS, ARM_DAMPING
            base = mode.get("base")
            if base is not None:
                base.damping, base.force_limit = BASE_DAMPING, BASE_FORCE_LIMIT
        return configs

    @property
    def _sensor_configs(self):
        return [c for c in super()._sensor_configs if c.uid == CAMERA_UID]

    def _load_articulation(self, initial_pose=None):
        """ManiSkill's loading, with Fetch's URDF document parsed once per process (``_urdf_parsed_once``)."""
        with _urdf_parsed_once():
            super()._load_articulation(initial_pose)


_PARSED_URDF: dict[tuple, object] = {}


@contextmanager
def _urdf_parsed_once():
    """Inside the block SAPIEN's URDF loader takes the parsed document (``urchin.URDF``) of a URDF text it has
    parsed before from memory: every scene rebuild loads the same Fetch, and parsing it was a quarter of
    building the robot. The loader only reads the document to make the scene's builders, so the robot
    built from it is the one built from a fresh parse (the release's rows are unchanged)."""
    from lxml import etree
    from sapien.wrapper import urdf_loader

    parse = urdf_loader.URDF

    class ParsedOnce:
        @classmethod
        def _from_xml(cls, node, path, lazy_load_meshes):
            key = (path, lazy_load_meshes, etree.tostring(node))
            if key not in _PARSED_URDF:
                _PARSED_URDF[key] = parse._from_xml(node, path, lazy_load_meshes=lazy_load_meshes)
            return _PARSED_URDF[key]

    urdf_loader.URDF = ParsedOnce
    try:
        yield
    finally:
        urdf_loader.URDF = parse


@register_env(ENV_ID, max_episode_steps=None, override=True)
class SCODHomeEnv(BaseEnv):
    """Fetch in a procedural home; no reward (a data generator, not a task)."""

    SUPPORTED_ROBOTS = [AGENT_UID]

    def __init__(self, *args, layout: HomeLayout | None = None, robot_uids: str = AGENT_UID, **kwargs):
        self.layout = layout or build_layout(SceneConfig())
        self.home: dict[str, object] = {}
        super().__init__(*args, robot_uids=robot_uids, **kwargs)

    @property
    def _default_sim_config(self) -> SimConfig:
        # Stated, not defaulted: PhysX on the calling thread (no worker threads, so no dependence on the
        # machine's core count) and no CCD (its sweeps run vendor-dependent rcpps; scod_bench.core.numerics).
        return SimConfig(sim_freq=SIM_FREQ, control_freq=CONTROL_FREQ,
                         scene_config=PhysxSceneConfig(cpu_workers=0, enable_ccd=False))

    def _load_agent(self, options: dict) -> None:
        super()._load_agent(options, sapien.Pose())

    def _load_scene(self, options: dict) -> None:
        if options and options.get("layout") is not None:
            self.layout = options["layout"]
        self.home = build_home(self.scene, self.layout, load_catalogue())
        floor = self.home["floor"]
        floor.set_collision_group_bit(group=2, bit_idx=FETCH_WHEELS_COLLISION_BIT, bit=1)

    def _load_lighting(self, options: dict) -> None:
        build_lighting(self.scene, self.layout)

    def _initialize_episode(self, env_idx: torch.Tensor, options: dict) -> None:
        """Poses are set by the session (``SimSession.set_start``), not here."""

    def evaluate(self) -> dict:
        return {}

    def compute_dense_reward(self, obs, action, info):
        return torch.zeros(self.num_envs, device=self.device)

    def compute_normalized_dense_reward(self, obs, action, info):
        return torch.zeros(self.num_envs, device=self.device)

    # Public wrappers over BaseEnv internals used by the session ------------------

    def load_layout(self, layout: HomeLayout) -> None:
        """Rebuild the scene for ``layout``. ManiSkill's reset renders an observation the
        session never reads (~60 ms per rebuild on the CPU); it is skipped here."""
        self._skip_obs = True
        try:
            with ephemeral_textures(enabled=layout.palette == RANDOMIZED):
                self.reset(options={"reconfigure": True, "layout": layout})
        finally:
            self._skip_obs = False

    def get_obs(self, info: dict | None = None, unflattened: bool = False):
        if getattr(self, "_skip_obs", False):
            return {}
        return super().get_obs(info, unflattened)

    def apply_action(self, action: np.ndarray) -> None:
        """Advance one control step (0.1 s) with ``action`` without rendering observations."""
        self._step_action(action)

    def capture_camera(self) -> dict[str, np.ndarray]:
        """Render the head camera now: {"rgb": HxWx3 uint8, "segmentation": HxW int16 actor ids}.

        With ManiSkill's ``minimal`` shader (its CPU default) the two arrays are read straight from SAPIEN's
        pictures: ManiSkill's sensor path makes the same arrays through torch and also converts position
        and depth, which nothing here reads. Any other shader goes through ManiSkill's path."""
        sensor = self.scene.sensors[CAMERA_UID]
        if sensor.config.shader_config.shader_pack != "minimal" or self._hidden_objects:
            data = self._get_obs_sensor_data()[CAMERA_UID]
            return {"rgb": data["rgb"][0].cpu().numpy(), "segmentation": data["segmentation"][0, ..., 0].cpu().numpy()}
        self.scene.update_render(update_sensors=True, update_human_render_cameras=False)
        camera = sensor.camera._render_cameras[0]
        camera.take_picture()
        return {"rgb": camera.get_picture("Color")[..., :3], "segmentation": camera.get_picture("PositionSegmentation")[..., 3]}
