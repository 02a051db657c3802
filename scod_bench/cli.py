"""``scod-bench`` command line. Library code raises; only this module prints and exits."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .errors import ScodError
from .tuples import SCTuple

DEMO_SCENE_SEEDS = range(0, 8)


def _add_scene_args(p: argparse.ArgumentParser, out_help: str = "output directory (must not exist)") -> None:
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


def _configs(args):
    from .experiment import ActionConfig, ExperimentConfig
    from .sim.layout import SEEN_PALETTES, SceneConfig
    from .sim.session import CameraConfig

    scene = SceneConfig(args.scene_family, args.scene_seed, tuple(args.palettes or SEEN_PALETTES), args.object_set)
    camera = CameraConfig(args.fov, args.resolution)
    camera.validate()
    dofs = tuple(getattr(args, "dofs", None) or ActionConfig().dofs)
    from .sim.dofs import resolve_dofs

    resolve_dofs(dofs)
    return scene, ExperimentConfig(scene=scene, camera=camera, actions=ActionConfig(dofs=dofs))


def _backend(args):
    from .sim.session import BackendConfig

    return BackendConfig(sim="physx_cpu", render=args.render_device)


def _check_out(out: Path) -> None:
    if out.exists():
        raise ScodError(f"{out} already exists; choose another --out or remove it")


def _run_one(args, run) -> SCTuple:
    """Build the scene, open a session, ``run(session, layout, cfg)`` and write the tuple dir."""
    from .sim.layout import build_layout
    from .sim.session import SimSession
    from .tuple_io import write_tuple_dir

    scene, cfg = _configs(args)
    _check_out(args.out)
    layout = build_layout(scene)
    session = SimSession(layout, cfg.camera, _backend(args))
    try:
        tup = run(session, layout, cfg)
    finally:
        session.close()
    write_tuple_dir(tup, args.out)
    return tup


def cmd_experiment(args) -> int:
    from .experiment import run_sc_experiment

    tup = _run_one(args, lambda s, layout, cfg: run_sc_experiment(
        s, layout, args.seed, cfg, situation=args.situation, record=args.record_mcap))
    if args.record_mcap:
        from .mcap_log import write_experiment_mcap

        write_experiment_mcap(tup, args.out / "experiment.mcap")
    _summary(tup, args.out)
    return 0


def cmd_procedural(args) -> int:
    from .procedural import run_procedural_tuple

    tup = _run_one(args, lambda s, layout, cfg: run_procedural_tuple(s, layout, args.seed, cfg, outcome=args.outcome))
    _summary(tup, args.out)
    return 0


def _summary(tup, out: Path) -> None:
    d = tup.meta.get("diagnostics", {})
    flag = " (ambiguous: " + "; ".join(tup.meta.get("ambiguous_reasons", [])) + ")" if tup.ambiguous else ""
    print(f"{out}: outcome={tup.outcome}{flag} mask_pixels={d.get('mask_pixels')} "
          f"max_joint_diff={d.get('max_joint_diff')}")


def _parse_shard(text: str) -> tuple[int, int]:
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise ScodError(f"--shard must look like I/N (e.g. 0/4), got '{text}'") from None
    if not (n >= 1 and 0 <= i < n):
        raise ScodError(f"--shard {text}: need N >= 1 and 0 <= I < N")
    return i, n


def cmd_generate(args) -> int:
    from .generate import GenerateRequest, generate_split
    from .splits import load_spec

    spec = load_spec(args.split, args.version)
    n = spec.size(args.size)
    size_name = args.size if not str(args.size).isdigit() else "custom"
    req = GenerateRequest(spec, size_name, n, args.out, workers=args.workers, shard=_parse_shard(args.shard),
                          shard_size=args.shard_size, record_mcap=args.record_mcap)
    result = generate_split(req, progress=not args.quiet)
    for path in result["repaired"]:
        print(f"{path}: did not match manifest.json; generated it again")
    if result["complete"]:
        print(f"{args.out}: {n} tuples of {spec.dataset_id} in {req.n_shards} shard(s); manifest.json and README.md written")
    else:
        print(f"{args.out}: this run's shards are done; {len(result['missing'])} shard(s) of other --shard "
              "runs are missing, so no manifest yet (run the same command for them)")
    return 0


def cmd_download(args) -> int:
    from .download import DownloadRequest, download_split

    req = DownloadRequest(args.split, args.version, args.size, args.out, args.source, args.endpoint)
    res = download_split(req, progress=not args.quiet)
    print(f"{res['out']}: {res['files']} file(s) verified against manifest.json ({res['reused']} already present)")
    return 0


def cmd_publish(args) -> int:
    from .publish import PublishRequest, publish_split

    if (args.to is None) == (args.repo_id is None):
        raise ScodError("give exactly one of --to DIR|hf://OWNER/NAME and --repo-id OWNER/NAME")
    to = args.to or f"hf://{args.repo_id}"
    where = publish_split(PublishRequest(args.split_dir, to, args.endpoint, args.overwrite, args.version))
    print(f"published {args.split_dir} -> {where}")
    return 0


def cmd_train(args) -> int:
    from .train import TrainRequest, read_config_file, train

    model_over, train_over = read_config_file(args.config)
    for key in ("steps", "batch_size"):
        if getattr(args, key) is not None:
            train_over[key] = getattr(args, key)
    req = TrainRequest(args.model, args.data, args.out, args.val, model_over, train_over, args.device, args.resume)
    res = train(req, progress=not args.quiet)
    val = res["val"] or {}
    summary = ", ".join(f"{k} {v:.3f}" for k, v in val.items() if isinstance(v, float))
    print(f"{args.out}: {res['step']} steps, final loss {res['loss']}; val: {summary or 'not run'}; "
          f"weights {res['model_path']}")
    return 0


def cmd_predict(args) -> int:
    from .predict import PredictRequest, predict

    res = predict(PredictRequest(args.model, args.checkpoint, args.data, args.out, args.swap, args.batch_size,
                                 args.device, args.threads), progress=not args.quiet)
    print(f"{args.out}: {res['tuples']} predictions by {res['model']} ({res['ms_per_pair']:.1f} ms per pair)")
    return 0


def cmd_show(args) -> int:
    from .show import ShowRequest, show

    h, w = show(ShowRequest(args.data, args.out, args.predictions, tuple(args.ids) if args.ids else None,
                            args.sample, args.seed, args.scale))
    print(f"wrote {args.out} ({w}x{h} px)")
    return 0


def cmd_map(args) -> int:
    from .immovable_map import MapConfig, ModelClassifier, config_meta, oracle, run_maps, write_map
    from .sim.layout import build_layout
    from .sim.session import SimSession
    from .versions import software_versions

    checkpoints = args.checkpoint or []
    if not args.oracle and args.model is None and not checkpoints:
        raise ScodError("give --oracle, --model NAME and/or --checkpoint CKPT [CKPT ...]")
    if args.model is not None and len(checkpoints) > 1:
        raise ScodError("--model names the model of a single --checkpoint; drop it to compare several")
    scene, exp_cfg = _configs(args)
    cfg = MapConfig(args.grid, args.headings, args.experiments, args.seed)
    classifiers, names = {}, {}
    if args.oracle:
        classifiers["oracle"], names["oracle"] = oracle, "oracle (exact labeller)"
    from .train import load_model

    specs = [(args.model, c) for c in checkpoints] or ([(args.model, None)] if args.model else [])
    for model_name, ckpt in specs:
        model, name = load_model(model_name, ckpt)
        key = name if name not in classifiers else f"{name}-{len(classifiers)}"
        classifiers[key], names[key] = ModelClassifier(model), f"{name} ({ckpt})" if ckpt else name
    layout = build_layout(scene)
    session = SimSession(layout, exp_cfg.camera, _backend(args))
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


def cmd_examples(args) -> int:
    """One unambiguous SC-experiment of each outcome, as PNG + JSON."""
    from .examples import run_examples

    results = run_examples(args.out, progress=True)
    print(json.dumps({k: str(v) for k, v in results.items()}, indent=2))
    return 0


def cmd_demo(args) -> int:
    """The main job: generate, predict, evaluate, submit, render, figures, map, table."""
    from .demo import DemoConfig, run_demo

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
    print(f"  leaderboard:  {files['leaderboard']['json']} (+ README.md, index.html)")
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
    from .doctor import run_doctor

    rep = run_doctor()
    width = max(len(k) for k, _ in rep.lines)
    for k, v in rep.lines:
        print(f"{k:<{width}}  {v}")
    for p in rep.problems:
        print(f"problem: {p}", file=sys.stderr)
    return 0 if rep.ok else 1


def cmd_evaluate(args) -> int:
    from .evaluate import EvalConfig, evaluate, format_report
    from .atomic import write_atomic

    report = evaluate(args.predictions, args.data, EvalConfig(verify_files=not args.no_verify))
    print(format_report(report))
    if args.json:
        write_atomic(args.json, json.dumps(report, indent=1) + "\n")
        print(f"report: {args.json}")
    return 0


def cmd_submit(args) -> int:
    from .leaderboard import Method, Submission, format_metric, submit

    official = {"yes": True, "no": False}[args.official_train]
    sub = Submission(args.predictions, args.data, Method(args.name, args.description, args.url, args.parameters),
                     args.submitter, args.notes, official)
    entry = submit(sub, args.leaderboard)
    m, d = entry["metrics"], entry["dataset"]
    print(f"added {entry['method']['name']!r} on {d['version']}/{d['split']} ({d['size']} tuples) to "
          f"{args.leaderboard}: movable IoU {format_metric(m['movable_iou'], False)}, immovable acc "
          f"{format_metric(m['immovable_accuracy'], True)}, free-space acc {format_metric(m['free_space_accuracy'], True)}")
    return 0


def cmd_leaderboard(args) -> int:
    from .atomic import write_atomic
    from .leaderboard import load, render

    text = render(load(args.leaderboard), args.format, args.sort)
    if args.out:
        write_atomic(args.out, text)
        print(f"wrote {args.out}")
    else:
        sys.stdout.write(text)
    return 0


def _add_leaderboard_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--leaderboard", type=Path, default=Path("leaderboard/leaderboard.json"),
                   help="leaderboard JSON (default: leaderboard/leaderboard.json)")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="scod-bench", description="Generate and inspect SC-experiments for the SCOD benchmark (SAPIEN + ManiSkill3, Fetch).")
    sub = p.add_subparsers(dest="command", required=True)

    e = sub.add_parser("experiment", help="run one SC-experiment and write obs/mask PNGs + meta.json",
                       description="Play a random action sequence in two orders from one start state in a "
                                   "procedural home and label the outcome from simulator state.")
    _add_scene_args(e)
    e.add_argument("--dofs", nargs="+", default=None,
                   help="DOFs to command (default: shoulder_pan_joint; also base_rotation, other arm/body joints)")
    e.add_argument("--situation", choices=["immovable", "object", "furniture-object", "open"], default=None,
                   help="force the start situation (default: drawn from the seed)")
    e.add_argument("--record-mcap", action="store_true",
                   help="also write DIR/experiment.mcap (images, masks, joint states, actions; Foxglove)")
    e.set_defaults(func=cmd_experiment)

    g = sub.add_parser("procedural", help="make one procedural training tuple (paper Sec. 2.3)")
    _add_scene_args(g)
    g.add_argument("--outcome", choices=["identical", "different", "moved"], default=None,
                   help="force the tuple kind (default: drawn from the seed)")
    g.set_defaults(func=cmd_procedural)

    gen = sub.add_parser("generate", help="generate a versioned split (Parquet shards + manifest + card)",
                         description="Generate split NAME of a dataset version from its spec in splits/<version>/. "
                                     "Deterministic (tuple i depends only on version, split and i), sharded "
                                     "and resumable: run the same command again after a kill.")
    gen.add_argument("--split", required=True, help="split name, e.g. train, val, test-id, test-gen")
    gen.add_argument("--version", default="v1",
                     help="dataset version, optionally +variant: v1+res256 renders the same tuples at 256x256 "
                          "(variants in splits/<version>/variants/; default: v1)")
    gen.add_argument("--size", default="mini", help="mini, full or a number of tuples (default: mini)")
    gen.add_argument("--out", type=Path, required=True, help="split directory (created; resumed if present)")
    gen.add_argument("--workers", type=int, default=1, help="worker processes, one simulator each (default: 1)")
    gen.add_argument("--shard", default="0/1", help="I/N: make only shards j with j %% N == I (default: 0/1)")
    gen.add_argument("--shard-size", type=int, default=None, help="rows per Parquet shard (default: the spec's)")
    gen.add_argument("--record-mcap", action="store_true",
                     help="also write one MCAP log per SC-experiment under DIR/mcap/ (not in the manifest)")
    gen.add_argument("--quiet", action="store_true", help="no progress bar")
    gen.set_defaults(func=cmd_generate)

    dl = sub.add_parser("download", help="download a split and verify every file against its manifest",
                        description="Fetch <version>/<size>/<split>/ from the Hub, a mirror or a directory; "
                                    "every file is re-hashed; partial downloads resume.")
    dl.add_argument("--split", required=True, help="split name, e.g. test-id")
    dl.add_argument("--version", default="v1", help="dataset version, also the Hub revision (default: v1)")
    dl.add_argument("--size", default="mini", choices=["mini", "full"], help="default: mini")
    dl.add_argument("--out", type=Path, required=True, help="split directory to fill")
    dl.add_argument("--source", default="hf://scod-bench/scod-bench",
                    help="hf://OWNER/NAME (default hf://scod-bench/scod-bench), http(s)://mirror or a directory")
    dl.add_argument("--endpoint", default=None, help="Hugging Face Hub endpoint (default: $HF_ENDPOINT or the Hub)")
    dl.add_argument("--quiet", action="store_true", help="no progress bar")
    dl.set_defaults(func=cmd_download)

    pb = sub.add_parser("publish", help="publish a generated split to a mirror directory or the Hugging Face Hub",
                        description="Verify SPLIT_DIR against its manifest, then copy it to "
                                    "TO/<version>/<size>/<split>/ (a directory that any static web server turns "
                                    "into a download mirror) or upload it to hf://OWNER/NAME and move the tag named "
                                    "after the dataset version to that commit ($HF_TOKEN or the Hub login "
                                    "authenticates).")
    pb.add_argument("split_dir", type=Path, help="a complete split directory (manifest.json, README.md, data/)")
    pb.add_argument("--to", default=None, help="mirror root directory or hf://OWNER/NAME")
    pb.add_argument("--repo-id", default=None, help="Hub dataset repo OWNER/NAME (same as --to hf://OWNER/NAME)")
    pb.add_argument("--version", default=None, help="refuse unless the split is this dataset version, e.g. v1")
    pb.add_argument("--endpoint", default=None, help="Hugging Face Hub endpoint (default: $HF_ENDPOINT or the Hub)")
    pb.add_argument("--overwrite", action="store_true", help="replace a different split already at the destination")
    pb.set_defaults(func=cmd_publish)

    ev = sub.add_parser("evaluate", help="score a predictions file (JSONL, COCO RLE masks) against a split",
                        description="Score predictions with the standard protocol: movable-object IoU, immovable "
                                    "and free-space accuracy (95 %% bootstrap CIs), confusion matrix, per-factor "
                                    "and per-size breakdowns, order-swap consistency. Needs only the core install.")
    ev.add_argument("predictions", type=Path, help="predictions .jsonl (schema: scod_bench/schemas/predictions.schema.json)")
    ev.add_argument("--data", type=Path, required=True, help="split directory (manifest.json + data/*.parquet)")
    ev.add_argument("--json", type=Path, default=None, help="also write the full report as JSON here")
    ev.add_argument("--no-verify", action="store_true", help="skip re-hashing the split's files")
    ev.set_defaults(func=cmd_evaluate)

    sm = sub.add_parser("submit", help="evaluate predictions and add them to a leaderboard JSON",
                        description="Run the evaluator on PREDICTIONS and append the result to the leaderboard "
                                    "(created with the paper's reference rows if missing). Refuses a dataset "
                                    "version mismatch and an exact duplicate; safe to run concurrently.")
    sm.add_argument("predictions", type=Path, help="predictions .jsonl")
    sm.add_argument("--data", type=Path, required=True, help="split directory the predictions are for")
    sm.add_argument("--name", required=True, help="method name shown on the leaderboard")
    sm.add_argument("--description", default="", help="one-line method description")
    sm.add_argument("--url", default=None, help="code or paper URL")
    sm.add_argument("--parameters", type=int, default=None, help="number of model parameters")
    sm.add_argument("--submitter", default="", help="who submits (name or handle)")
    sm.add_argument("--notes", default="", help="free text: training budget, device...")
    sm.add_argument("--official-train", choices=["yes", "no"], default="yes",
                    help="trained only on the official train split? (default: yes)")
    _add_leaderboard_arg(sm)
    sm.set_defaults(func=cmd_submit)

    lb = sub.add_parser("leaderboard", help="render the leaderboard as Markdown, HTML or JSON",
                        description="Render leaderboard.json: one table per test split (and size); Markdown "
                                    "sorted by --sort, HTML sortable by clicking a metric header.")
    _add_leaderboard_arg(lb)
    lb.add_argument("--format", choices=["md", "html", "json"], default="md", help="default: md")
    lb.add_argument("--sort", choices=["movable_iou", "immovable_accuracy", "free_space_accuracy"],
                    default="movable_iou", help="Markdown sort key (default: movable_iou)")
    lb.add_argument("--out", type=Path, default=None, help="output file (default: stdout)")
    lb.set_defaults(func=cmd_leaderboard)

    tr = sub.add_parser("train", help="train a mask model (registered name or path/to/file.py:Class)",
                        description="Train with the model's own loss and original optimiser recipe (BCE with "
                                    "logits), checkpoints every N steps, --resume after a kill, validation with "
                                    "the evaluator's metrics, RUN_DIR/metrics.jsonl. Models without parameters "
                                    "(naive) are fitted on --val instead.")
    tr.add_argument("--model", required=True, help="naive, flownet-s, flownet-s-small, raft, raft-small or FILE.py:Class")
    tr.add_argument("--data", type=Path, required=True, help="train split directory")
    tr.add_argument("--val", type=Path, default=None, help="val split directory (validation, and fitting naive)")
    tr.add_argument("--config", type=Path, default=None,
                    help='JSON {"model": {...Config fields}, "train": {...TrainConfig fields}}')
    tr.add_argument("--steps", type=int, default=None, help="override the number of optimiser steps")
    tr.add_argument("--batch-size", type=int, default=None, help="override the batch size")
    tr.add_argument("--out", type=Path, required=True, help="run directory")
    tr.add_argument("--device", default="cpu", help="cpu or cuda (default: cpu)")
    tr.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    tr.add_argument("--quiet", action="store_true", help="no progress bar")
    tr.set_defaults(func=cmd_train)

    pr = sub.add_parser("predict", help="write predictions (JSONL, RLE masks) of a model on a split",
                        description="Run a model over every tuple of a split and write the evaluator's "
                                    "predictions format; --swap also runs it on (obs2, obs1).")
    pr.add_argument("--model", default=None, help="model name (optional with --checkpoint, which names its model)")
    pr.add_argument("--checkpoint", type=Path, default=None, help="RUN_DIR/model.pt or a step checkpoint")
    pr.add_argument("--data", type=Path, required=True, help="split directory")
    pr.add_argument("--out", type=Path, required=True, help="predictions .jsonl to write")
    pr.add_argument("--swap", action="store_true", help="also predict on swapped inputs (order-swap consistency)")
    pr.add_argument("--batch-size", type=int, default=16, help="default: 16")
    pr.add_argument("--device", default="cpu", help="cpu or cuda (default: cpu)")
    pr.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    pr.add_argument("--quiet", action="store_true", help="no progress bar")
    pr.set_defaults(func=cmd_predict)

    mp = sub.add_parser("map", help="map P(different) over a home: immovable objects vs free space",
                        description="Place Fetch at every free grid position (and headings) of a procedural home, "
                                    "play K SC-experiments per pose, classify them (exact labeller or a model) and "
                                    "plot P(different) per position; scored (AUROC, accuracy) against the "
                                    "geometric truth 'an immovable object lies in the swept reach'.")
    _add_scene_args(mp, out_help="output directory: map.png, map.csv, map.json, or one subdirectory per "
                                 "predictor when several are given (overwritten)")
    mp.add_argument("--grid", type=float, default=0.5, help="grid step, m (default: 0.5)")
    mp.add_argument("--headings", type=int, default=8, help="base yaws per position (default: 8)")
    mp.add_argument("--experiments", type=int, default=3, help="SC-experiments per pose (default: 3)")
    mp.add_argument("--oracle", action="store_true", help="classify with the exact labeller (combinable with models)")
    mp.add_argument("--model", default=None, help="classify with this model (name or FILE.py:Class)")
    mp.add_argument("--checkpoint", type=Path, nargs="+", default=None,
                    help="model weights (RUN_DIR/model.pt); several give one map each from the same experiments")
    mp.set_defaults(func=cmd_map)

    sh = sub.add_parser("show", help="draw a grid of tuples (images, true and predicted masks) as a PNG",
                        description="One row per tuple: obs1, obs2, the true masks over them and, with "
                                    "--predictions, the predicted masks, the predicted outcome and the IoU.")
    sh.add_argument("--data", type=Path, required=True, help="split directory")
    sh.add_argument("--predictions", type=Path, default=None, help="predictions .jsonl for the same split")
    sh.add_argument("--ids", nargs="+", default=None, help="tuple ids to show (default: a sample)")
    sh.add_argument("--sample", type=int, default=6, help="rows when --ids is not given, balanced over outcomes (default: 6)")
    sh.add_argument("--seed", type=int, default=0, help="sampling seed (default: 0)")
    sh.add_argument("--scale", type=int, default=2, help="pixel scale of each image (default: 2)")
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

    ex = sub.add_parser("examples", help="one unambiguous SC-experiment of each outcome, as PNG + JSON")
    ex.add_argument("--out", type=Path, default=Path("out/examples"), help="output directory (default: out/examples)")
    ex.set_defaults(func=cmd_examples)

    doc = sub.add_parser("doctor", help="check Python, torch, SAPIEN/ManiSkill and the Vulkan device")
    doc.set_defaults(func=cmd_doctor)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    t0 = time.time()
    try:
        rc = args.func(args)
    except ScodError as exc:
        print(f"scod-bench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`
        sys.stderr.close()
        return 0
    if args.command not in ("doctor", "leaderboard"):
        print(f"done in {time.time() - t0:.1f} s", file=sys.stderr)
    return rc


if __name__ == "__main__":
    sys.exit(main())
