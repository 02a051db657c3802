"""``scod-bench train`` and ``predict``: fit a mask model, write its predictions."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from scod_bench.core.atomic import check_output_file
from scod_bench.core.errors import ScodError
from scod_bench.data.manifest import read_manifest
from scod_bench.data.split_format import is_split_name
from scod_bench.models.template import write_template
from scod_bench.models.tta import VIEW_SETS

from .common import add_trust_flag, model_help, whole


def cmd_train(args) -> int:
    from scod_bench.models.train import TrainRequest, config_model, read_config_file, train

    model = config_model(args.config, args.model, args.trust_model_file)
    model_over, train_over = read_config_file(args.config)
    for key in ("steps", "batch_size"):
        if getattr(args, key) is not None:
            train_over[key] = getattr(args, key)
    req = TrainRequest(model, args.data, args.out, args.val, model_over, train_over, args.device, args.resume,
                       args.init)
    try:
        res = train(req, progress=not args.quiet)
    except KeyboardInterrupt:
        from scod_bench.models.train import last_checkpoint_step

        step = last_checkpoint_step(args.out)
        saved = f"last checkpoint: step {step:,}" if step is not None else "no checkpoint yet (it restarts at step 0)"
        print(f"scod-bench train: interrupted; {saved} in {args.out}/checkpoints; continue with:\n  "
              f"{resume_command(args)}", file=sys.stderr)
        return 130
    val = res["val"] or {}
    summary = ", ".join(f"{k} {v:.3f}" for k, v in val.items() if isinstance(v, float))
    chosen = f" (the best validation pass, step {res['selected_step']:,})" if res.get("selected_step") is not None \
        and res["val"] is not None else ""
    print(f"{args.out}: {res['step']} steps, final loss {res['loss']}; last val: {summary or 'not run'}; "
          f"weights {res['model_path']}{chosen}")
    return 0


def resume_command(args) -> str:
    """The ``scod-bench train ... --resume`` command that continues the run ``args`` started."""
    import shlex

    words = ["scod-bench", "train"]
    for flag, value in (("--model", args.model), ("--config", args.config), ("--data", args.data),
                        ("--val", args.val), ("--steps", args.steps), ("--batch-size", args.batch_size),
                        ("--out", args.out), ("--init", args.init)):
        if value is not None:
            words += [flag, str(value)]
    if args.device != "cpu":
        words += ["--device", args.device]
    return shlex.join(words + ["--resume"] + (["--quiet"] if args.quiet else []))


def cmd_predict(args) -> int:
    import os
    import shutil

    from scod_bench.models.predict import PredictRequest, check_predict_options, predict

    check_predict_options(args.batch_size, args.threads, args.device)
    targets = _predict_targets(args.data, args.out)
    # several splits: every file is written under a staging folder and moved into place only when all are made
    staging = None if len(targets) == 1 else args.out / f".predict-{os.getpid()}"
    lines = []
    try:
        for data, out in targets:
            dest = out if staging is None else staging / out.name
            res = predict(PredictRequest(args.model, args.checkpoint, data, dest, args.swap, args.batch_size,
                                         args.device, args.threads, args.tta, args.trust_model_file),
                          progress=not args.quiet)
            views = "" if res["tta"] == "none" else f", test-time views {res['tta']}"
            lines.append(f"{out}: {res['tuples']} predictions by {res['model']}{views} "
                         f"({res['ms_per_pair']:.1f} ms per pair)")
        if staging is not None:
            for _, out in targets:
                os.replace(staging / out.name, out)
    finally:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
    print("\n".join(lines))
    return 0


def _predict_targets(data: list[Path], out: Path) -> list[tuple[Path, Path]]:
    """(split directory, predictions file) pairs: one --data writes --out; several write OUT/<split>.jsonl."""
    if len(data) == 1:
        check_output_file(out)
        return [(data[0], out)]
    if out.suffix == ".jsonl" or out.is_file():
        raise ScodError(f"with {len(data)} --data splits, --out is a directory (OUT/<split>.jsonl), not {out}")
    check_output_file(out / "x.jsonl")  # no file on the way to --out
    targets, seen = [], {}
    for d in data:
        split = read_manifest(d).get("split")
        if not is_split_name(split):
            raise ScodError(f"{d}/manifest.json names its split {str(split)[:80]!r}, not a split name like test-id; "
                            "generate or download the split again")
        if split in seen:
            raise ScodError(f"--data {seen[split]} and {d} are both split {split}; pass one directory per split")
        seen[split] = d
        targets.append((d, check_output_file(out / f"{split}.jsonl")))
    out.mkdir(parents=True, exist_ok=True)
    return targets


def cmd_calibrate(args) -> int:
    from scod_bench.models.calibrate import calibrate_checkpoint, choose_views

    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    fmt = lambda m: (f"movable IoU {m['movable_iou']:.3f}, immovable {100 * m['immovable_accuracy']:.1f} %, "  # noqa: E731
                     f"free space {100 * m['free_space_accuracy']:.1f} %")
    if args.fit == "views":
        res = choose_views(args.checkpoint, args.val, args.out, args.device, args.model, args.trust_model_file)
        print(f"{args.out}: {res['model']} with test-time views {res['views']}")
        for views, m in res["val"].items():
            print(f"  val, {views + ':':<10} {fmt(m)}, balanced {100 * m['balanced_accuracy']:.1f} %")
        return 0
    res = calibrate_checkpoint(args.checkpoint, args.val, args.out, args.device, args.model, args.trust_model_file)
    c, v, p = res["cleanup"], res["val"], res["val_plain"]
    print(f"{args.out}: {res['model']} with threshold {c['threshold']:g}, min blob area {c['min_area']} px")
    print(f"  val, threshold 0.5: {fmt(p)}")
    print(f"  val, fitted:        {fmt(v)}")
    return 0


def cmd_new_model(args) -> int:
    for path in write_template(args.name, args.out):
        print(f"wrote {path}")
    print(f"next: see {args.out / 'README.md'} (train, predict, submit, compare)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this group's subcommands to the ``scod-bench`` parser."""
    tr = sub.add_parser("train", help="train a mask model (registered name or path/to/file.py:Class)",
                        description="Train with the model's own loss and original optimiser recipe (BCE with "
                                    "logits), checkpoints every N steps, --resume after a kill, validation with "
                                    "the evaluator's metrics, RUN_DIR/metrics.jsonl. Models without parameters "
                                    "(naive) are fitted on --val instead.")
    tr.add_argument("--model", default=None, help=model_help("(optional when --config names its model_name) "))
    tr.add_argument("--data", type=Path, required=True, help="train split directory")
    tr.add_argument("--val", type=Path, default=None, help="val split directory (validation, and fitting naive)")
    tr.add_argument("--config", type=Path, default=None,
                    help='JSON {"model_name": NAME, "model": {...Config fields}, "train": {...TrainConfig '
                         'fields}}; baselines/configs/ holds each baseline\'s recipe')
    tr.add_argument("--steps", type=whole(1, 10**9), default=None, help="override the number of optimiser steps")
    tr.add_argument("--batch-size", type=whole(1, 1 << 16), default=None, help="override the batch size")
    tr.add_argument("--out", type=Path, required=True, help="run directory")
    tr.add_argument("--device", default="cpu", help="cpu or cuda (default: cpu)")
    tr.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    tr.add_argument("--init", type=Path, default=None, metavar="CKPT",
                    help="fine-tune: start from these weights (a checkpoint of the same model and config)")
    tr.add_argument("--quiet", action="store_true", help="no progress bar")
    add_trust_flag(tr, "a --config whose model_name is a FILE.py:Class")
    tr.set_defaults(func=cmd_train)

    pr = sub.add_parser("predict", help="write predictions (JSONL, RLE masks) of a model on a split",
                        description="Run a model over every tuple of a split and write the evaluator's "
                                    "predictions format; --swap also runs it on (obs2, obs1).")
    pr.add_argument("--model", default=None, help=model_help("(optional with --checkpoint, which names its model) "))
    pr.add_argument("--checkpoint", type=Path, default=None, help="RUN_DIR/model.pt or a step checkpoint")
    pr.add_argument("--data", type=Path, nargs="+", required=True,
                    help="split directory, or several (then --out is a directory: OUT/<split>.jsonl each)")
    pr.add_argument("--out", type=Path, required=True,
                    help="predictions .jsonl to write (a directory with several --data; evaluate-all reads them)")
    pr.add_argument("--swap", action="store_true", help="also predict on swapped inputs (order-swap consistency)")
    pr.add_argument("--tta", choices=VIEW_SETS, default=None,
                    help="test-time views averaged with the plain one: flip (mirrored), swap (inputs in the other "
                         "order; not with --swap) or both; default: the checkpoint's (calibrate --fit views), else none")
    pr.add_argument("--batch-size", type=int, default=16, help="default: 16")
    pr.add_argument("--device", default="cpu", help="cpu or cuda (default: cpu)")
    pr.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    pr.add_argument("--quiet", action="store_true", help="no progress bar")
    add_trust_flag(pr, "a --checkpoint of a FILE.py:Class model, without --model")
    pr.set_defaults(func=cmd_predict)

    cb = sub.add_parser("calibrate", help="fit a mask threshold and blob floor, or test-time views, on val (a checkpoint copy)",
                        description="Predict the mask probabilities of CHECKPOINT's model on VAL once, score a grid "
                                    "of probability thresholds x minimum connected-component areas (--fit cleanup) "
                                    "or the test-time view sets none, flip, swap, flip+swap (--fit views) with the "
                                    "evaluator (mean of the three headline metrics) and write OUT: the same weights "
                                    "with the chosen setting, which predict applies.")
    cb.add_argument("--checkpoint", type=Path, required=True, help="a model.pt")
    cb.add_argument("--model", default=None,
                    help="the FILE.py:Class to load a file model's checkpoint into (registered models need none)")
    add_trust_flag(cb, "a --checkpoint of a FILE.py:Class model, without --model")
    cb.add_argument("--val", type=Path, required=True, help="the validation split to fit on (never a test split)")
    cb.add_argument("--out", type=Path, required=True, help="calibrated checkpoint to write")
    cb.add_argument("--fit", choices=("cleanup", "views"), default="cleanup",
                    help="what to fit: the mask threshold and blob floor, or the test-time views (default: cleanup)")
    cb.add_argument("--device", default="cpu", help="cpu or cuda (default: cpu)")
    cb.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    cb.set_defaults(func=cmd_calibrate)

    nm = sub.add_parser("new-model", help="write a runnable model file, train config and README for a new architecture",
                        description="Write OUT/<name>.py (a MaskModel subclass with a Config and a recipe), "
                                    "OUT/<name>.json (a training config) and OUT/README.md with the commands that "
                                    "train, predict, submit and compare it. Nothing is overwritten.")
    nm.add_argument("name", help="model name, lower case with '-' (e.g. my-net)")
    nm.add_argument("--out", type=Path, required=True, help="directory to write into (created)")
    nm.set_defaults(func=cmd_new_model)
