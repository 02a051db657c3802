"""``scod-bench map``, ``show``, ``demo``, ``examples`` and ``doctor``: figures, the main job and checks."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from scod_bench.core.errors import ScodError
from scod_bench.core.versions import software_versions
from scod_bench.tools.learning_curves import draw, read_run, until

from .common import add_scene_args, add_trust_flag, backend_config, finite, scene_configs, whole


def cmd_map(args) -> int:
    from scod_bench.sim.layout import build_layout
    from scod_bench.sim.session import SimSession
    from scod_bench.tools.immovable_map import MapConfig, ModelClassifier, config_meta, oracle, run_maps, write_map

    checkpoints = args.checkpoint or []
    if args.out.exists() and not args.out.is_dir():
        raise ScodError(f"--out {args.out} is a file; give a directory for the map")
    if not args.oracle and args.model is None and not checkpoints:
        raise ScodError("give --oracle, --model NAME and/or --checkpoint CKPT [CKPT ...]")
    if args.model is not None and len(checkpoints) > 1:
        raise ScodError("--model names the model of a single --checkpoint; drop it to compare several")
    scene, exp_cfg = scene_configs(args)
    cfg = MapConfig(args.grid, args.headings, args.experiments, args.seed)
    classifiers, names = {}, {}
    if args.oracle:
        classifiers["oracle"], names["oracle"] = oracle, "oracle (exact labeller)"
    from scod_bench.models.checkpoint import load_model

    specs = [(args.model, c) for c in checkpoints] or ([(args.model, None)] if args.model else [])
    for model_name, ckpt in specs:
        model, name = load_model(model_name, ckpt, trust_model_file=args.trust_model_file)
        key = name if name not in classifiers else f"{name}-{len(classifiers)}"
        classifiers[key], names[key] = ModelClassifier(model), f"{name} ({ckpt})" if ckpt else name
    layout = build_layout(scene)
    session = SimSession(layout, exp_cfg.camera, backend_config(args))
    try:
        maps = run_maps(session, layout, cfg, classifiers, exp_cfg)
    finally:
        session.close()
    single = len(maps) == 1
    for key, points in maps.items():
        out = args.out if single else args.out / key
        meta = {"scene": f"{scene.family}/{scene.scene_seed}", "predictor": names[key], "config": config_meta(cfg),
                "dofs": list(exp_cfg.actions.dofs), "software": software_versions()}
        score = write_map(out, layout, points, meta)
        auc = "n/a" if score["auroc"] is None else f"{score['auroc']:.3f}"
        acc = "n/a" if score["accuracy"] is None else f"{score['accuracy']:.3f}"
        print(f"{out}: {names[key]}: {score['poses']} poses ({score['immovable_in_reach']} with an immovable object "
              f"in reach); AUROC {auc}, accuracy {acc}; map.png, map.csv, map.json")
    return 0


def cmd_curves(args) -> int:
    labels = args.label or []
    if labels and len(labels) != len(args.runs):
        raise ScodError(f"--label: give one label per run ({len(args.runs)}), or none")
    runs = [read_run(d, labels[i] if labels else None) for i, d in enumerate(args.runs)]
    if args.until is not None:
        runs = [until(r, args.until) for r in runs]
    draw(runs, args.out, args.metric, args.smooth, args.title)
    for r in runs:
        sel = f", selected step {r.selected:,}" if r.selected is not None else ""
        print(f"{r.name}: {len(r.loss)} loss points, {len(r.val)} validation passes, {r.samples:,} samples{sel}")
    print(f"wrote {args.out}")
    return 0


def cmd_show(args) -> int:
    from scod_bench.tools.show import ShowRequest, show

    h, w = show(ShowRequest(args.data, args.out, args.predictions, tuple(args.ids) if args.ids else None,
                            args.sample, args.seed, args.scale, args.errors, args.iou_below))
    print(f"wrote {args.out} ({w}x{h} px)")
    return 0


def cmd_examples(args) -> int:
    """One unambiguous SC-experiment of each outcome, as PNG + JSON."""
    from scod_bench.tools.examples import run_examples

    results = run_examples(args.out, progress=True)
    print(json.dumps({k: str(v) for k, v in results.items()}, indent=2))
    return 0


def cmd_demo(args) -> int:
    """The main job: generate, predict, evaluate, submit, render, figures, map, table."""
    from scod_bench.tools.demo import DemoConfig, run_demo

    if args.workers < 1 or args.threads < 1:
        raise ScodError("--workers and --threads must be >= 1")
    cfg = DemoConfig(out=args.out, size=args.size, checkpoints=args.checkpoints, workers=args.workers,
                     threads=args.threads, progress=not args.quiet)
    summary = run_demo(cfg)
    print(summary["table"])
    files = summary["files"]
    print("Files:")
    print(f"  splits:       {cfg.out / 'data' / cfg.version / cfg.size}/<split>/")
    print(f"  predictions:  {cfg.out / 'predictions'}/<baseline>/<split>.jsonl")
    print(f"  reports:      {cfg.out / 'reports'}/<baseline>/<split>.json")
    print(f"  leaderboard:  {files['leaderboard']['json']} (+ README.md, ablations.md, index.html)")
    for split, path in files.get("figures", {}).items():
        print(f"  figure:       {path}")
    for pred, path in files.get("map", {}).items():
        print(f"  map:          {path} ({pred})")
    print(f"  this table:   {files['results']}; timings and paths: {cfg.out / 'summary.json'}")
    steps = summary["steps"]
    reused = sum(s["reused"] for s in steps)
    print(f"{len(steps)} steps ({reused} reused) in {summary['seconds']:.0f} s")
    return 0


def cmd_doctor(args) -> int:
    from scod_bench.tools.doctor import run_doctor

    rep = run_doctor()
    width = max(len(k) for k, _ in rep.lines)
    for k, v in rep.lines:
        print(f"{k:<{width}}  {v}")
    for p in rep.problems:
        print(f"problem: {p}", file=sys.stderr)
    return 0 if rep.ok else 1


def register(sub: argparse._SubParsersAction) -> None:
    """Add this group's subcommands to the ``scod-bench`` parser."""
    mp = sub.add_parser("map", help="map P(different) over a home: immovable objects vs free space",
                        description="Place Fetch at every free grid position (and headings) of a procedural home, "
                                    "play K SC-experiments per pose, classify them (exact labeller or a model) and "
                                    "plot P(different) per position; scored (AUROC, accuracy) against the "
                                    "geometric truth 'an immovable object lies in the swept reach'.")
    add_scene_args(mp, out_help="output directory: map.png, map.csv, map.json, or one subdirectory per "
                                 "predictor when several are given (overwritten)")
    mp.add_argument("--grid", type=finite(0.05, 10.0), default=0.5, help="grid step, m (default: 0.5)")
    mp.add_argument("--headings", type=whole(1, 360), default=8, help="base yaws per position (default: 8)")
    mp.add_argument("--experiments", type=whole(1, 1000), default=3, help="SC-experiments per pose (default: 3)")
    mp.add_argument("--oracle", action="store_true", help="classify with the exact labeller (combinable with models)")
    mp.add_argument("--model", default=None, help="classify with this model (name or FILE.py:Class)")
    mp.add_argument("--checkpoint", type=Path, nargs="+", default=None,
                    help="model weights (RUN_DIR/model.pt); several give one map each from the same experiments")
    add_trust_flag(mp, "a --checkpoint of a FILE.py:Class model, without --model")
    mp.set_defaults(func=cmd_map)

    sh = sub.add_parser("show", help="draw a grid of tuples (images, true and predicted masks) as a PNG",
                        description="One row per tuple: obs1, obs2, the true masks over them and, with "
                                    "--predictions, the predicted masks, the predicted outcome and the IoU.")
    sh.add_argument("--data", type=Path, required=True, help="split directory")
    sh.add_argument("--predictions", type=Path, default=None, help="predictions .jsonl for the same split")
    sh.add_argument("--ids", nargs="+", default=None, help="tuple ids to show (default: a sample)")
    sh.add_argument("--sample", type=whole(1, 10_000), default=6, help="rows when --ids is not given, balanced over outcomes (default: 6)")
    sh.add_argument("--seed", type=int, default=0, help="sampling seed (default: 0)")
    sh.add_argument("--scale", type=whole(1, 16), default=2, help="pixel scale of each image (default: 2)")
    sh.add_argument("--errors", action="store_true",
                    help="with --predictions: only the errors, worst first (wrong outcomes, then moved tuples by "
                         "pair IoU below --iou-below), at most --sample rows")
    sh.add_argument("--iou-below", type=float, default=0.5, help="--errors: a moved tuple below this pair IoU is an "
                                                                  "error (default: 0.5)")
    sh.add_argument("--out", type=Path, required=True, help="PNG to write")
    sh.set_defaults(func=cmd_show)

    d = sub.add_parser("demo", help="the main job: mini splits -> baselines -> evaluate -> leaderboard -> figures -> map",
                       description="The embedded default end to end on the CPU: generate the v1 splits, predict the "
                                   "shipped baseline checkpoints on every test split, evaluate, submit to a local "
                                   "leaderboard copy and render it, draw qualitative grids and an immovable-object "
                                   "map, print the results table. A rerun reuses every verified result.")
    d.add_argument("--out", type=Path, default=Path("out/demo"), help="output directory (default: out/demo)")
    d.add_argument("--size", default="mini", help="split size: mini, full or a number of tuples (default: mini)")
    d.add_argument("--checkpoints", type=Path, default=Path("baselines/checkpoints"),
                   help="directory of the shipped baseline checkpoints (default: baselines/checkpoints)")
    d.add_argument("--workers", type=int, default=2, help="generation worker processes (default: 2)")
    d.add_argument("--threads", type=int, default=2, help="torch CPU threads for prediction (default: 2)")
    d.add_argument("--quiet", action="store_true", help="no progress output")
    d.set_defaults(func=cmd_demo)

    cu = sub.add_parser("curves", help="draw the learning curves of training runs (loss and a validation metric)",
                        description="Read RUN_DIR/run.json and RUN_DIR/metrics.jsonl of each scod-bench train run "
                                    "and draw its training loss and a validation metric against training samples "
                                    "seen, the selected pass starred. baselines/runs/ holds the shipped baselines' "
                                    "records: draw yours next to them.")
    cu.add_argument("runs", type=Path, nargs="+", metavar="RUN_DIR", help="run directories (train --out)")
    cu.add_argument("--out", type=Path, required=True, help="figure file, .svg or .png")
    cu.add_argument("--metric", default="movable_iou",
                    help="validation metric: movable_iou, balanced_accuracy, immovable_accuracy, free_space_accuracy"
                         ", score (the run's select_on sum), or one size bin's movable IoU: movable_iou_0-1%%, "
                         "movable_iou_1-2%%, movable_iou_2-5%%, movable_iou_5-100%% (default: movable_iou)")
    cu.add_argument("--label", nargs="+", default=None, help="legend names, one per run (default: directory names)")
    cu.add_argument("--smooth", type=whole(1, 10_000), default=20, help="loss: trailing mean over N logged points (default: 20)")
    cu.add_argument("--title", default=None, help="figure title")
    cu.add_argument("--until", type=whole(1, 10 ** 12), default=None, metavar="SAMPLES",
                    help="draw each run up to this many training samples (runs of different lengths at equal "
                         "samples; default: all of each)")
    cu.set_defaults(func=cmd_curves)

    ex = sub.add_parser("examples", help="one unambiguous SC-experiment of each outcome, as PNG + JSON")
    ex.add_argument("--out", type=Path, default=Path("out/examples"), help="output directory (default: out/examples)")
    ex.set_defaults(func=cmd_examples)

    doc = sub.add_parser("doctor", help="check Python, torch, SAPIEN/ManiSkill and the Vulkan device")
    doc.set_defaults(func=cmd_doctor)
