"""``scod-bench evaluate``, ``compare``, ``submit``, ``retire`` and ``leaderboard``: score predictions and keep the
leaderboard."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from scod_bench.core.atomic import check_output_file, write_atomic
from scod_bench.core.errors import ScodError
from scod_bench.data.manifest import sha256_of


def cmd_evaluate(args) -> int:
    from scod_bench.evaluation.evaluate import EvalConfig, evaluate_with_scores, format_report

    if args.json:
        check_output_file(args.json)  # before the work, not after the report is printed
    elif args.per_tuple:
        raise ScodError("--per-tuple adds the per-tuple results to the --json report; pass --json OUT too")
    report, scores = evaluate_with_scores(args.predictions, args.data, EvalConfig(verify_files=not args.no_verify))
    print(format_report(report))
    if args.per_tuple:
        report["tuples"] = scores.records()
    if args.json:
        write_atomic(args.json, json.dumps(report, indent=1) + "\n")
        print(f"report: {args.json}")
    return 0


def cmd_evaluate_all(args) -> int:
    from scod_bench.evaluation.evaluate import EvalConfig
    from scod_bench.evaluation.evaluate_all import evaluate_all, format_table, pair_splits, score_all

    if args.json:
        check_output_file(args.json)
    elif args.per_tuple:
        raise ScodError("--per-tuple adds the per-tuple results to the --json report; pass --json OUT too")
    if args.leaderboard is not None and not args.name:
        raise ScodError("evaluate-all --leaderboard submits every split: pass --name (and submit's other fields)")
    if args.leaderboard is not None and args.no_verify:
        raise ScodError("evaluate-all --leaderboard scores verified splits only: drop --no-verify")
    pairs = pair_splits(args.predictions, args.data)
    scored = score_all(pairs, EvalConfig(verify_files=not args.no_verify))
    result = evaluate_all(pairs, per_tuple=args.per_tuple, scored=scored)
    added = []
    if args.leaderboard is not None:  # every entry checked (duplicates too) before any is written
        from scod_bench.evaluation.leaderboard.store import submit_all

        added = submit_all([_submission(args, p.predictions, p.data) for p in pairs], args.leaderboard,
                           scored=[scored[p.split] for p in pairs])
    print(format_table(result))
    if args.json:
        write_atomic(args.json, json.dumps(result, indent=1) + "\n")
        print(f"report: {args.json}")
    for p, entry in zip(pairs, added):
        print(f"added {entry['method']['name']!r} on {p.split} ({entry['dataset']['size']} tuples, "
              f"{entry['track']} track, release {entry['release'] or 'none matched'}) to {args.leaderboard}")
    return 0


def _training_data(text: str) -> tuple[str, ...]:
    """``--training-data`` value: comma-separated items; ``none`` (or empty) for no training."""
    items = tuple(s.strip() for s in text.split(",") if s.strip())
    return () if items in ((), ("none",)) else items


def cmd_submit(args) -> int:
    from scod_bench.evaluation.leaderboard import backfill_scores, format_metric, submit

    if args.leaderboard is None:
        args.leaderboard = Path("leaderboard/leaderboard.json")
        if not args.leaderboard.is_file():
            raise ScodError(f"no --leaderboard given and there is no {args.leaderboard} here; pass --leaderboard "
                            "PATH (a new file there starts with the paper's rows)")
    if args.backfill:
        for e in backfill_scores(args.predictions, args.data, args.leaderboard):
            print(f"per-tuple scores attached to {e['method']['name']!r} on {e['dataset']['split']} "
                  f"({e['dataset']['size_name']}): {e['scores']['path']}")
        return 0
    if not args.name:
        raise ScodError("submit needs --name (the method name shown on the leaderboard), or --backfill")
    entry = submit(_submission(args, args.predictions, args.data), args.leaderboard)
    m, d = entry["metrics"], entry["dataset"]
    print(f"added {entry['method']['name']!r} on {d['version']}/{d['split']} ({d['size']} tuples) to "
          f"{args.leaderboard} ({entry['track']} track{', ablation' if entry['ablation'] else ''}, release "
          f"{entry['release'] or 'none matched'}): movable IoU {format_metric(m['movable_iou'], False)}, immovable "
          f"acc {format_metric(m['immovable_accuracy'], True)}, free-space acc "
          f"{format_metric(m['free_space_accuracy'], True)}")
    return 0


def cmd_leaderboard(args) -> int:
    from scod_bench.evaluation.leaderboard import load, missing_scores, render

    doc = load(args.leaderboard)
    text = render(doc, args.format, args.sort, path=Path(args.leaderboard), page=args.page, main_size=args.main_size)
    lost = missing_scores(doc, args.leaderboard)
    if lost and args.format != "json":
        print(f"scod-bench leaderboard: {len(lost)} entries' per-tuple scores are missing under "
              f"{Path(args.leaderboard).parent / 'scores'}/ (the folder belongs with the leaderboard file; copy it "
              "beside it): their significance marks and size tables are left out", file=sys.stderr)
    if args.out:
        write_atomic(args.out, text)
        print(f"wrote {args.out}")
    else:
        sys.stdout.write(text)
    return 0


def cmd_compare(args) -> int:
    from scod_bench.evaluation.compare import CompareConfig, compare_methods, format_comparison, plot_comparison
    from scod_bench.evaluation.evaluate import EvalConfig
    from scod_bench.evaluation.metrics import BootstrapConfig

    if not 100 <= args.resamples <= 1_000_000:
        raise ScodError(f"--resamples must be between 100 and 1,000,000, got {args.resamples}")
    if not 0 < args.alpha < 1:
        raise ScodError(f"--alpha must be between 0 and 1, got {args.alpha}")
    cfg = CompareConfig(BootstrapConfig(resamples=args.resamples), args.alpha, EvalConfig(verify_files=not args.no_verify),
                        args.reference)
    for out in (args.json, args.plot):
        if out:
            check_output_file(out)
    if args.leaderboard is not None:
        from scod_bench.evaluation.leaderboard import compare_entries

        if args.data is not None or args.names or args.split is None:
            raise ScodError("compare --leaderboard PATH --split SPLIT [--size SIZE] \"method A\" \"method B\" ...: "
                            "give entry names instead of files, and no --data or --names")
        report = compare_entries(args.leaderboard, args.split, args.size, [str(p) for p in args.predictions], cfg)
    else:
        if args.data is None:
            raise ScodError("compare needs --data DIR (the split the predictions are for), or --leaderboard PATH")
        report = compare_methods(args.predictions, args.data, args.names, cfg)
    print(format_comparison(report), end="")
    if args.json:
        write_atomic(args.json, json.dumps(report, indent=1) + "\n")
        print(f"report: {args.json}")
    if args.plot:
        plot_comparison(report, args.plot)
        print(f"figure: {args.plot}")
    return 0


def _committed_sha256(commit: str, path: str) -> str:
    """sha256 of ``path`` as ``commit`` holds it (``git show``, run in the current directory)."""
    import hashlib
    import subprocess

    if commit.startswith("-") or path.startswith("-"):
        raise ScodError(f"retire: --commit {commit[:80]!r} / checkpoint {path[:80]!r} starts with '-'; give a commit "
                        "hash or branch name and a repo-relative path")
    try:  # --end-of-options: neither the commit nor the path is ever read as an option of git's
        r = subprocess.run(["git", "show", "--end-of-options", f"{commit}:{path}"], capture_output=True, timeout=300)
    except FileNotFoundError:
        raise ScodError("retire reads the checkpoint from git: install git and run it in the repository root")
    if r.returncode != 0:
        raise ScodError(f"git show {commit}:{path} failed ({r.stderr.decode(errors='replace').strip() or 'no output'}); "
                        "give a commit that holds the checkpoint, run from the repository root")
    return hashlib.sha256(r.stdout).hexdigest()


def cmd_retire(args) -> int:
    from scod_bench.evaluation.leaderboard import Retirement, retire

    path = Path(args.checkpoint).as_posix()
    sha = _committed_sha256(args.commit, path)
    if Path(path).is_file() and sha256_of(Path(path)) != sha:
        raise ScodError(f"{path} in the work tree differs from {args.commit}:{path}; give the commit that holds "
                        "this file")
    changed = retire(Retirement(path, sha, args.commit, tuple(args.short_name), args.rename), args.leaderboard)
    print(f"{len(changed)} entries of {', '.join(map(repr, args.short_name))} flagged as ablations"
          f"{f', renamed {args.rename!r}' if args.rename else ''}, noting {path} (sha256 {sha[:12]}...) at "
          f"{args.commit}; now git rm {path}")
    return 0


def _add_method_args(p: argparse.ArgumentParser) -> None:
    """What an entry says of its method (``submit``, ``evaluate-all --leaderboard``)."""
    p.add_argument("--description", default="", help="one-line method description")
    p.add_argument("--url", default=None, help="code or paper URL")
    p.add_argument("--parameters", type=int, default=None, help="number of model parameters")
    p.add_argument("--submitter", default="", help="who submits (name or handle)")
    p.add_argument("--notes", default="", help="free text: training budget, device...")
    p.add_argument("--training-data", type=_training_data, default=None, metavar="SPLIT[,SPLIT...]",
                   help="what the method was trained on: comma-separated split names (e.g. train or "
                        "train-dr,train-dr-drift) or free-text items; required; 'none' for a method without "
                        "training")
    p.add_argument("--track", choices=["standard", "open"], default=None,
                   help="standard: trained only on the release's official training split(s), model selection on "
                        "val; open: anything else (default: standard when every --training-data item is an "
                        "official training split, else open)")
    p.add_argument("--short-name", default=None,
                   help="name in tables and charts, at most 40 characters (default: --name if that short)")
    p.add_argument("--ablation", action="store_true",
                   help="a variant or training stage of a method: listed with the ablations, not in the main table")


def _submission(args, predictions: Path, data: Path):
    from scod_bench.evaluation.leaderboard import Method, Submission

    return Submission(predictions, data, Method(args.name, args.description, args.url, args.parameters,
                                                args.short_name),
                      args.submitter, args.notes, args.training_data, args.track, args.ablation)


def _add_leaderboard_arg(p: argparse.ArgumentParser, creates: bool = False) -> None:
    if creates:  # submit: a new file only where it is asked for
        p.add_argument("--leaderboard", type=Path, default=None,
                       help="leaderboard JSON, created (with the paper's rows) if missing (default: an existing "
                            "leaderboard/leaderboard.json)")
        return
    p.add_argument("--leaderboard", type=Path, default=Path("leaderboard/leaderboard.json"),
                   help="leaderboard JSON (default: leaderboard/leaderboard.json)")


def register(sub: argparse._SubParsersAction) -> None:
    """Add this group's subcommands to the ``scod-bench`` parser."""
    ev = sub.add_parser("evaluate", help="score a predictions file (JSONL, COCO RLE masks) against a split",
                        description="Score predictions with the standard protocol: movable-object IoU, immovable "
                                    "and free-space accuracy (95 % bootstrap CIs), confusion matrix, per-factor "
                                    "and per-size breakdowns, order-swap consistency. Needs only the core install.")
    ev.add_argument("predictions", type=Path, help="predictions .jsonl (schema: scod_bench/evaluation/schemas/predictions.schema.json)")
    ev.add_argument("--data", type=Path, required=True, help="split directory (manifest.json + data/*.parquet)")
    ev.add_argument("--json", type=Path, default=None, help="also write the full report as JSON here")
    ev.add_argument("--per-tuple", action="store_true",
                    help="with --json: add \"tuples\", one record per tuple (id, true and predicted outcome, "
                         "pair IoU, swap results, moved-object size, factors)")
    ev.add_argument("--no-verify", action="store_true", help="skip re-hashing the split's files")
    ev.set_defaults(func=cmd_evaluate)

    ea = sub.add_parser("evaluate-all", help="score one method's predictions on several splits, one table",
                        description="Score predictions files on their splits in one command: each file's split "
                                    "is read from its ids (v1/test-gen/000123) and its split directory is "
                                    "DATA/<split>. Prints one row per split (test splits in table order) and "
                                    "which of the five test splits were not given; with --leaderboard, submits "
                                    "each split's result as submit does.")
    ea.add_argument("predictions", type=Path, nargs="+", help="predictions .jsonl files, one per split")
    ea.add_argument("--data", type=Path, required=True,
                    help="directory holding one split directory per split (DATA/test-id/manifest.json, ...)")
    ea.add_argument("--json", type=Path, default=None,
                    help='also write {"splits": {split: evaluate\'s report}, "missing": [...]} here')
    ea.add_argument("--per-tuple", action="store_true", help="with --json: per-tuple results in each report")
    ea.add_argument("--no-verify", action="store_true", help="skip re-hashing the splits' files")
    ea.add_argument("--leaderboard", type=Path, default=None,
                    help="also submit each split's result to this leaderboard JSON (created with the paper's rows if "
                         "missing), with --name and the fields below, as submit does; every file is scored first")
    ea.add_argument("--name", default=None, help="--leaderboard: the method name shown on the leaderboard")
    _add_method_args(ea)
    ea.set_defaults(func=cmd_evaluate_all)

    cp = sub.add_parser("compare", help="paired comparison of predictions files on the same split (Δ, CIs, p-values)",
                        description="Compare predictions files 2..k with the first on the same tuples: paired, "
                                    "outcome-stratified bootstrap of the differences in movable IoU, immovable, "
                                    "free-space and balanced accuracy (95 % CIs, two-sided p-values), an exact "
                                    "McNemar test on outcome correctness, Holm's correction over the comparisons, "
                                    "and the same differences per factor and per moved-object size.")
    cp.add_argument("predictions", type=Path, nargs="+",
                    help="two or more predictions .jsonl (with --leaderboard: entry names); the first is the reference")
    cp.add_argument("--data", type=Path, default=None, help="split directory all files are for")
    cp.add_argument("--leaderboard", type=Path, default=None,
                    help="compare stored entries of this leaderboard JSON by name, from their per-tuple scores")
    cp.add_argument("--split", default=None, help="--leaderboard: the entries' split, e.g. test-id")
    cp.add_argument("--size", default="full", help="--leaderboard: the entries' size name (default: full)")
    cp.add_argument("--names", nargs="+", default=None, help="method names, one per file (default: file names)")
    cp.add_argument("--reference", default=None, metavar="NAME",
                    help="the method the others are compared with: a --names name, a file's stem or an entry name "
                         "(default: the first)")
    cp.add_argument("--json", type=Path, default=None, help="also write the full report as JSON here")
    cp.add_argument("--plot", type=Path, default=None, help="also draw movable IoU and its Δ per size bin (PNG)")
    cp.add_argument("--resamples", type=int, default=5000, help="bootstrap resamples (default: 5000)")
    cp.add_argument("--alpha", type=float, default=0.05, help="significance level after Holm (default: 0.05)")
    cp.add_argument("--no-verify", action="store_true", help="skip re-hashing the split's files")
    cp.set_defaults(func=cmd_compare)

    sm = sub.add_parser("submit", help="evaluate predictions and add them to a leaderboard JSON",
                        description="Run the evaluator on PREDICTIONS and append the result to the leaderboard "
                                    "(created with the paper's reference rows if missing). Refuses a dataset "
                                    "version mismatch and an exact duplicate; safe to run concurrently.")
    sm.add_argument("predictions", type=Path, help="predictions .jsonl")
    sm.add_argument("--data", type=Path, required=True, help="split directory the predictions are for")
    sm.add_argument("--name", default=None, help="method name shown on the leaderboard (required unless --backfill)")
    sm.add_argument("--backfill", action="store_true",
                    help="add no entry: attach per-tuple scores to the existing entries with these predictions "
                         "(submitted before scores were kept) if the re-evaluation reproduces their metrics")
    _add_method_args(sm)
    _add_leaderboard_arg(sm, creates=True)
    sm.set_defaults(func=cmd_submit)

    rt = sub.add_parser("retire", help="flag the entries of a checkpoint leaving the tree as ablations and say "
                                       "how to get it back",
                        description="Before git rm of a checkpoint: flag every entry of the given short names as an "
                                    "ablation (optionally renaming them, to free the short name for a successor) and "
                                    "append to their notes the checkpoint's sha256 and the git show command that "
                                    "restores it from COMMIT. Run from the repository root; reads the file with git.")
    rt.add_argument("checkpoint", help="repo-relative path of the checkpoint, e.g. baselines/checkpoints/x.pt")
    rt.add_argument("--commit", required=True, help="a commit that holds the checkpoint (it stays reachable on main)")
    rt.add_argument("--short-name", action="append", required=True,
                    help="short name of the entries scored with it (repeat for several)")
    rt.add_argument("--rename", default=None, help="new short name for those entries (with one --short-name)")
    _add_leaderboard_arg(rt)
    rt.set_defaults(func=cmd_retire)

    lb = sub.add_parser("leaderboard", help="render the leaderboard as Markdown, HTML or JSON",
                        description="Render leaderboard.json: a main table (one row per method on the full test "
                                    "splits, track and release, method details), then every entry (ablations, "
                                    "superseded and reduced-size entries) in one table per split and size. "
                                    "Markdown: --page main (README.md) or ablations (ablations.md); HTML: one "
                                    "page with both, charts, sortable by clicking a metric header.")
    _add_leaderboard_arg(lb)
    lb.add_argument("--format", choices=["md", "html", "json"], default="md", help="default: md")
    lb.add_argument("--page", choices=["main", "ablations"], default="main",
                    help="Markdown page: main (README.md) or ablations (ablations.md) (default: main)")
    lb.add_argument("--main-size", default="full",
                    help="size name of the splits the main table ranks (default: full)")
    lb.add_argument("--sort", choices=["movable_iou", "immovable_accuracy", "free_space_accuracy"],
                    default="movable_iou", help="Markdown sort key (default: movable_iou)")
    lb.add_argument("--out", type=Path, default=None, help="output file (default: stdout)")
    lb.set_defaults(func=cmd_leaderboard)
