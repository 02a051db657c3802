"""``scod-bench experiment`` and ``procedural``: one SC-experiment or one procedural tuple into a directory."""

from __future__ import annotations

import argparse
from pathlib import Path

from scod_bench.core.tuples import SCTuple

from .common import add_scene_args, backend_config, check_out, scene_configs


def _run_one(args, run) -> SCTuple:
    """Build the scene, open a session, ``run(session, layout, cfg)`` and write the tuple dir."""
    from scod_bench.generation.tuple_io import write_tuple_dir
    from scod_bench.sim.layout import build_layout
    from scod_bench.sim.session import SimSession

    scene, cfg = scene_configs(args)
    check_out(args.out)
    layout = build_layout(scene)
    session = SimSession(layout, cfg.camera, backend_config(args))
    try:
        tup = run(session, layout, cfg)
    finally:
        session.close()
    write_tuple_dir(tup, args.out)
    return tup


def cmd_experiment(args) -> int:
    from scod_bench.generation.experiment import run_sc_experiment

    tup = _run_one(args, lambda s, layout, cfg: run_sc_experiment(
        s, layout, args.seed, cfg, situation=args.situation, record=args.record_mcap))
    if args.record_mcap:
        from scod_bench.generation.mcap_log import write_experiment_mcap

        write_experiment_mcap(tup, args.out / "experiment.mcap")
    _summary(tup, args.out)
    return 0


def cmd_procedural(args) -> int:
    from scod_bench.generation.procedural import run_procedural_tuple

    tup = _run_one(args, lambda s, layout, cfg: run_procedural_tuple(s, layout, args.seed, cfg, outcome=args.outcome))
    _summary(tup, args.out)
    return 0


def _summary(tup, out: Path) -> None:
    d = tup.meta.get("diagnostics", {})
    flag = " (ambiguous: " + "; ".join(tup.meta.get("ambiguous_reasons", [])) + ")" if tup.ambiguous else ""
    print(f"{out}: outcome={tup.outcome}{flag} mask_pixels={d.get('mask_pixels')} "
          f"max_joint_diff={d.get('max_joint_diff')}")


def register(sub: argparse._SubParsersAction) -> None:
    """Add this group's subcommands to the ``scod-bench`` parser."""
    e = sub.add_parser("experiment", help="run one SC-experiment and write obs/mask PNGs + meta.json",
                       description="Play a random action sequence in two orders from one start state in a "
                                   "procedural home and label the outcome from simulator state.")
    add_scene_args(e)
    e.add_argument("--dofs", nargs="+", default=None,
                   help="DOFs to command (default: shoulder_pan_joint; also base_rotation, other arm/body joints)")
    e.add_argument("--situation", choices=["immovable", "object", "furniture-object", "open"], default=None,
                   help="force the start situation (default: drawn from the seed)")
    e.add_argument("--record-mcap", action="store_true",
                   help="also write DIR/experiment.mcap (images, masks, joint states, actions; Foxglove)")
    e.set_defaults(func=cmd_experiment)

    g = sub.add_parser("procedural", help="make one procedural training tuple (paper Sec. 2.3)")
    add_scene_args(g)
    g.add_argument("--outcome", choices=["identical", "different", "moved"], default=None,
                   help="force the tuple kind (default: drawn from the seed)")
    g.set_defaults(func=cmd_procedural)
