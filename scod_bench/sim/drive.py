"""Drive Fetch straight from its 13-float action: the drive targets ManiSkill's controllers set, without
their per-step tensor machinery.

Each control step ManiSkill turns the action into tensors, clips and scales it per controller, reads the
joint positions, adds, and sets every joint's drive target through a tensor-to-array round trip (about a
quarter of an SC-experiment's time on the CPU). :class:`DirectDrive` does the same float32 arithmetic in
the same order on NumPy arrays and hands PhysX the same float32 values, then steps the physics
``substeps`` times. It reads the controllers' settings from ManiSkill's own controller objects and
refuses (``UnsupportedController``) any it does not reproduce, so a changed ManiSkill cannot silently
change the physics. ``tests/test_sim_fast_paths.py`` compares the targets PhysX holds after every step,
both ways.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class UnsupportedController(RuntimeError):
    """A ManiSkill controller whose drive targets ``DirectDrive`` does not reproduce."""


@dataclass(frozen=True)
class _Scale:
    """ManiSkill's ``clip_and_scale_action`` for one controller: ``mid + half * clip(a, -1, 1)`` (float32)."""

    mid: np.ndarray
    half: np.ndarray

    @classmethod
    def of(cls, controller) -> "_Scale":
        lo = controller.action_space_low.numpy().astype(np.float32)
        hi = controller.action_space_high.numpy().astype(np.float32)
        return cls(0.5 * (hi + lo), 0.5 * (hi - lo))

    def __call__(self, a: np.ndarray) -> np.ndarray:
        return self.mid + self.half * np.minimum(np.maximum(a, _MINUS_ONE), _ONE)  # clip; NaN is refused earlier


_ONE, _MINUS_ONE = np.float32(1), np.float32(-1)


@dataclass(frozen=True)
class _Group:
    """One controller: its slice of the action, its joints (PhysX objects) and their qpos indices."""

    kind: str  # "delta" (target = qpos + scaled), "mimic" (absolute, mirrored), "base" (ego-centric velocity)
    start: int
    end: int
    joints: tuple
    qpos_index: np.ndarray
    scale: _Scale
    controls: tuple[int, ...] = ()
    """A mimic controller's control joints (positions within ``joints``), in the order of its actions."""
    mimic: tuple[tuple[int, int], ...] = ()
    """(mimic joint, control joint) positions within ``joints``; multiplier 1, offset 0."""


def _is(controller, name: str) -> bool:
    return type(controller).__name__ == name


def _group(uid: str, controller, start: int, end: int) -> _Group:
    cfg = controller.config
    joints = tuple(j._objs[0] for j in controller.joints)
    index = controller.active_joint_indices.numpy().astype(np.intp)
    if not getattr(cfg, "normalize_action", False):
        raise UnsupportedController(f"controller '{uid}' does not normalize its action")
    if _is(controller, "PDBaseForwardVelController"):
        return _Group("base", start, end, joints, index, _Scale.of(controller))
    if getattr(cfg, "interpolate", True) or getattr(cfg, "use_target", True):
        raise UnsupportedController(f"controller '{uid}' interpolates or accumulates its targets")
    if _is(controller, "PDJointPosController") and cfg.use_delta:
        return _Group("delta", start, end, joints, index, _Scale.of(controller))
    if _is(controller, "PDJointPosMimicController") and not cfg.use_delta:
        if not (np.all(controller._multiplier.numpy() == 1) and np.all(controller._offset.numpy() == 0)):
            raise UnsupportedController(f"controller '{uid}' mimics with a multiplier or an offset")
        pairs = tuple(zip(controller.mimic_joint_indices.numpy().ravel().tolist(),
                          controller.mimic_control_joint_indices.numpy().ravel().tolist()))
        controls = tuple(controller.control_joint_indices.numpy().tolist())  # torch.unique: sorted
        if len(controls) != end - start or sorted({*controls, *(m for m, _ in pairs)}) != list(range(len(joints))):
            raise UnsupportedController(f"controller '{uid}': not every joint is a control or a mimic joint")
        return _Group("mimic", start, end, joints, index, _Scale.of(controller), controls, pairs)
    raise UnsupportedController(f"controller '{uid}' ({type(controller).__name__}) is not reproduced")


class DirectDrive:
    """The drive of one built robot (rebuild it with the scene). ``apply(action)`` = one control step."""

    def __init__(self, env):
        controller = env.agent.controller
        if not _is(controller, "CombinedController") or env.scene.gpu_sim_enabled:
            raise UnsupportedController("only a CombinedController on the CPU simulation is reproduced")
        self._px = env.scene.px
        self._articulation = env.agent.robot._objs[0]
        self._substeps = int(env._sim_steps_per_control)
        self._groups = tuple(_group(uid, c, *controller.action_mapping[uid])
                             for uid, c in controller.controllers.items())

    def qpos(self) -> np.ndarray:
        """Active joint positions, (n,) float32, in the articulation's order."""
        return self._articulation.get_qpos()

    def targets(self, action: np.ndarray) -> list[tuple[object, str, np.ndarray]]:
        """(PhysX joint, "drive_target" or "drive_velocity_target", (1,) float32) for ``action`` (13,) float32,
        as ManiSkill's controllers compute them from the current joint positions."""
        a = np.asarray(action, np.float32)
        if np.isnan(a).any():
            raise ValueError(f"action holds NaN: {a}")
        q = self.qpos()
        out: list[tuple[object, str, np.ndarray]] = []
        for g in self._groups:
            scaled = g.scale(a[g.start:g.end])
            if g.kind == "delta":
                target = q[g.qpos_index] + scaled
                out += [(j, "drive_target", target[i:i + 1]) for i, j in enumerate(g.joints)]
            elif g.kind == "mimic":
                target = np.empty(len(g.joints), np.float32)
                target[list(g.controls)] = scaled
                for mimic, control in g.mimic:
                    target[mimic] = target[control] * np.float32(1.0) + np.float32(0.0)
                out += [(j, "drive_target", target[i:i + 1]) for i, j in enumerate(g.joints)]
            else:
                velocity = _base_velocity(scaled, q, g.qpos_index)
                out += [(j, "drive_velocity_target", velocity[i:i + 1]) for i, j in enumerate(g.joints)]
        return out

    def apply(self, action: np.ndarray) -> None:
        """Set the drive targets of ``action`` and advance one control step (``substeps`` physics steps)."""
        for joint, name, value in self.targets(action):
            setattr(joint, name, value)
        for _ in range(self._substeps):
            self._px.step()


def _base_velocity(scaled: np.ndarray, q: np.ndarray, index: np.ndarray) -> np.ndarray:
    """ManiSkill's ``PDBaseForwardVelController``: (forward, yaw rate) -> (vx, vy, yaw rate) in the world,
    (3,) float32.

    With no forward speed (every SC-experiment: no DOF drives forward) the world velocity is (+0, +0):
    torch's batched matrix product of a zero vector sums into a zero accumulator, so no sign of cos or
    sin reaches it (``tests/test_sim_fast_paths.py`` checks this against the torch code over thousands
    of yaws in all four quadrants). Otherwise it is ManiSkill's own torch code, on the same tensor layout."""
    if scaled[0] == 0:
        return np.array([0.0, 0.0, scaled[1]], np.float32)
    return _maniskill_base_velocity(scaled, q, index)


def _maniskill_base_velocity(scaled: np.ndarray, q: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``PDBaseForwardVelController.set_action``'s arithmetic as ManiSkill writes it: ``q`` the (n,) float32
    joint positions, ``index`` the base joints' positions in it (x, y, yaw); (3,) float32."""
    import torch

    action = torch.from_numpy(np.ascontiguousarray(scaled, np.float32))[None]
    ori = torch.from_numpy(q[None])[..., torch.from_numpy(index)][:, 2]
    rot = torch.zeros(1, 2, 2)
    rot[:, 0, 0], rot[:, 0, 1] = torch.cos(ori), -torch.sin(ori)
    rot[:, 1, 0], rot[:, 1, 1] = torch.sin(ori), torch.cos(ori)
    move = action.clone()
    move[:, 1] = 0
    vel = (rot @ move.float().unsqueeze(-1)).squeeze(-1)
    return torch.hstack([vel, action[:, 1:]])[0].numpy()
