"""Arguments and helpers shared by several command groups."""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

from scod_bench.core.errors import ScodError
from scod_bench.models import list_models
from scod_bench.sim.dofs import resolve_dofs


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr with exit code 2, like every other error."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def whole(low: int, high: int | None = None):
    """An argparse ``type``: a whole number in ASCII digits (``３`` is no number here), ``low <= n <= high``."""
    def parse(text: str) -> int:
        if not re.fullmatch(r"[+-]?[0-9]{1,18}", text.strip()):
            raise argparse.ArgumentTypeError(f"{text[:40]!r} is not a whole number")
        n = int(text)
        if n < low or (high is not None and n > high):
            raise argparse.ArgumentTypeError(f"{n} is out of range: give {low}" + (f" to {high:,}" if high is not None
                                                                                  else " or more"))
        return n
    parse.__name__ = "whole number"
    return parse


def finite(above: float | None = None, at_most: float | None = None):
    """An argparse ``type``: a finite decimal number, ``> above`` and ``<= at_most`` where given."""
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text[:40]!r} is not a number") from None
        if not math.isfinite(x) or (above is not None and x <= above) or (at_most is not None and x > at_most):
            rng = " and ".join(([f"above {above:g}"] if above is not None else []) +
                               ([f"at most {at_most:g}"] if at_most is not None else []))
            raise argparse.ArgumentTypeError(f"{text[:40]} is not a finite number" + (f" {rng}" if rng else ""))
        return x
    parse.__name__ = "number"
    return parse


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
    p.add_argument("--scene-seed", type=whole(0), default=0, help="layout seed within the family (default: 0)")
    p.add_argument("--object-set", default="set-a", help="object set id (default: set-a)")
    p.add_argument("--palettes", nargs="+", default=None, help="palette ids the scene may use (default: the seen ones)")
    p.add_argument("--seed", type=whole(0), default=0, help="tuple seed: start pose, actions, permutation (default: 0)")
    p.add_argument("--fov", type=finite(), default=45.0,
                   help="head camera vertical field of view, degrees (default: 45)")
    p.add_argument("--resolution", type=whole(1, 4096), default=128,
                   help="image size in pixels, 128 or 256 (default: 128)")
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


def add_trust_flag(parser, what: str) -> None:
    """``--trust-model-file``: run the Python file that a checkpoint or config names (never by default)."""
    parser.add_argument("--trust-model-file", action="store_true",
                        help=f"run the Python file that {what} names (off: such a file runs only when --model "
                             "names it; checkpoints and configs are data, docs/security.md)")
