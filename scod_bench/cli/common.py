"""Arguments and helpers shared by several command groups."""

from __future__ import annotations

import argparse
from pathlib import Path

from scod_bench.core.errors import ScodError
from scod_bench.models import list_models
from scod_bench.sim.dofs import resolve_dofs


class LazyHelp(str):
    """A help text made only when ``--help`` prints it (argparse expands every help text with ``%``), so a
    parser can name what is expensive to list, such as the registered models, at no cost to other commands."""

    def __new__(cls, make):
        text = super().__new__(cls, "(computed when --help prints it)")
        text._make = make
        return text

    def __mod__(self, params):
        return self._make() % params


def model_help(prefix: str = "") -> LazyHelp:
    """``--model`` help naming every registered model (``scod_bench.models.list_models()``)."""
    def make() -> str:
        return f"{prefix}a registered model ({', '.join(list_models())}) or FILE.py:Class".replace("%", "%%")
    return LazyHelp(make)


def add_scene_args(p: argparse.ArgumentParser, out_help: str = "output directory (must not exist)") -> None:
    p.add_argument("--scene-family", default="apartment", help="scene family id (default: apartment)")
    p.add_argument("--scene-seed", type=int, default=0, help="layout seed within the family (default: 0)")
    p.add_argument("--object-set", default="set-a", help="object set id (default: set-a)")
    p.add_argument("--palettes", nargs="+", default=None, help="palette ids the scene may use (default: the seen ones)")
    p.add_argument("--seed", type=int, default=0, help="tuple seed: start pose, actions, permutation (default: 0)")
    p.add_argument("--fov", type=float, default=45.0, help="head camera vertical field of view, degrees (default: 45)")
    p.add_argument("--resolution", type=int, default=128, help="image size in pixels, 128 or 256 (default: 128)")
    p.add_argument("--render-device", choices=["cpu", "gpu"], default="cpu",
                   help="render on the CPU (lavapipe, default) or on a GPU when one is present")
    p.add_argument("--out", type=Path, required=True, help=out_help)


def scene_configs(args):
    from scod_bench.generation.experiment import ActionConfig, ExperimentConfig
    from scod_bench.sim.layout import SEEN_PALETTES, SceneConfig
    from scod_bench.sim.session import CameraConfig

    scene = SceneConfig(args.scene_family, args.scene_seed, tuple(args.palettes or SEEN_PALETTES), args.object_set)
    camera = CameraConfig(args.fov, args.resolution)
    camera.validate()
    dofs = tuple(getattr(args, "dofs", None) or ActionConfig().dofs)

    resolve_dofs(dofs)
    return scene, ExperimentConfig(scene=scene, camera=camera, actions=ActionConfig(dofs=dofs))


def backend_config(args):
    from scod_bench.sim.session import BackendConfig

    return BackendConfig(sim="physx_cpu", render=args.render_device)


def check_out(out: Path) -> None:
    if out.exists():
        raise ScodError(f"{out} already exists; choose another --out or remove it")
