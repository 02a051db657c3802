"""``scod-bench generate``, ``download`` and ``publish``: build, fetch and share versioned splits."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from scod_bench.core.atomic import write_atomic
from scod_bench.core.errors import ScodError
from scod_bench.data.download import DownloadRequest, download_split
from scod_bench.data.publish import PublishRequest, publish_split

from .common import whole


def _parse_shard(text: str) -> tuple[int, int]:
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise ScodError(f"--shard must look like I/N (e.g. 0/4), got '{text}'") from None
    if not (n >= 1 and 0 <= i < n):
        raise ScodError(f"--shard {text}: need N >= 1 and 0 <= I < N")
    return i, n


def cmd_generate(args) -> int:
    from scod_bench.generation.generate import GenerateRequest, generate_split
    from scod_bench.generation.splits import load_spec

    spec = load_spec(args.split, args.version)
    n = spec.size(args.size)
    size_name = "custom" if re.fullmatch(r"[0-9]+", str(args.size)) else args.size
    if args.out.exists() and not args.out.is_dir():
        raise ScodError(f"--out {args.out} is a file; give a split directory")
    if args.address is not None and args.engine != "ray":
        raise ScodError("--address needs --engine ray")
    workers = args.workers if args.workers is not None else (0 if args.engine == "ray" else 1)
    req = GenerateRequest(spec, size_name, n, args.out, workers=workers, shard=_parse_shard(args.shard),
                          shard_size=args.shard_size, record_mcap=args.record_mcap, engine=args.engine,
                          address=args.address)
    result = generate_split(req, progress=not args.quiet)
    for path in result["repaired"]:
        print(f"{path}: damaged or not the file manifest.json lists; generated it again")
    if result["complete"]:
        print(f"{args.out}: {n} tuples of {spec.dataset_id} in {req.n_shards} shard(s); manifest.json and README.md written")
    else:
        print(f"{args.out}: this run's shards are done; {len(result['missing'])} shard(s) of other --shard "
              "runs are missing, so no manifest yet (run the same command for them)")
    return 0


def _print_verdict(report) -> None:
    for line in report.lines():
        print(line)


def cmd_download(args) -> int:
    if args.source == "generate":
        return _download_by_generating(args)
    req = DownloadRequest(args.split, args.version, args.size, args.out, args.source, args.endpoint,
                          release_check=not args.no_release_check, release_file=args.release,
                          stall_s=args.stall_timeout)
    res = download_split(req, progress=not args.quiet)
    print(f"{res['out']}: {res['files']} file(s) verified against manifest.json ({res['reused']} already present)")
    print(res["release"] or "not checked against the release (--no-release-check)")
    return 0


def _download_by_generating(args) -> int:
    """``download --source generate``: make the split here, then verify it against the pinned release."""
    from scod_bench.data.release import load_release, release_entry
    from scod_bench.data.verify import verify_split
    from scod_bench.generation.generate import GenerateRequest, generate_split
    from scod_bench.generation.splits import load_spec

    release_entry(load_release(args.version.split("+")[0]), args.split, args.size)  # fail before generating
    spec = load_spec(args.split, args.version)
    workers = args.workers if args.workers is not None else (0 if args.engine == "ray" else 1)
    req = GenerateRequest(spec, args.size, spec.size(args.size), args.out, workers=workers, engine=args.engine,
                          address=args.address)
    result = generate_split(req, progress=not args.quiet)
    if not result["complete"]:
        raise ScodError(f"{args.out}: generation left shards missing ({', '.join(result['missing'])})")
    report = verify_split(args.out)
    print(f"{args.out}: {req.n_tuples} tuples of {spec.dataset_id} generated here")
    _print_verdict(report)
    return report.exit_code


def cmd_verify(args) -> int:
    import json

    from scod_bench.data.verify import verify_split

    report = verify_split(args.split_dir, args.release, args.reference)
    _print_verdict(report)
    if args.json is not None:
        write_atomic(args.json, json.dumps(report.to_json(), indent=1) + "\n")
    return report.exit_code


def cmd_pin(args) -> int:
    from scod_bench.data.release import pin_splits

    path = pin_splits(args.split_dirs, args.release)
    print(f"{path}: pinned {len(args.split_dirs)} split(s)")
    return 0


def cmd_publish(args) -> int:
    if (args.to is None) == (args.repo_id is None):
        raise ScodError("give exactly one of --to DIR|hf://OWNER/NAME and --repo-id OWNER/NAME")
    to = args.to or f"hf://{args.repo_id}"
    where = publish_split(PublishRequest(args.split_dir, to, args.endpoint, args.overwrite, args.version))
    print(f"published {args.split_dir} -> {where}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this group's subcommands to the ``scod-bench`` parser."""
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
    gen.add_argument("--workers", type=whole(0, 1024), default=None,
                     help="tuples made at once, one simulator each (default: 1 with --engine local; every CPU "
                          "of the Ray cluster with --engine ray)")
    gen.add_argument("--engine", choices=["local", "ray"], default="local",
                     help="local: worker processes on this machine; ray: Ray tasks on a cluster (pip install "
                          "'scod-bench[cluster]'); the bytes are the same (default: local)")
    gen.add_argument("--address", default=None,
                     help="--engine ray: address of an existing cluster, e.g. 10.0.0.5:6379 or auto "
                          "(default: start a local Ray instance)")
    gen.add_argument("--shard", default="0/1", help="I/N: make only shards j with j %% N == I (default: 0/1)")
    gen.add_argument("--shard-size", type=whole(1, 1_000_000), default=None, help="rows per Parquet shard (default: the spec's)")
    gen.add_argument("--record-mcap", action="store_true",
                     help="also write one MCAP log per SC-experiment under DIR/mcap/ (not in the manifest)")
    gen.add_argument("--quiet", action="store_true", help="no progress bar")
    gen.set_defaults(func=cmd_generate)

    dl = sub.add_parser("download", help="download a split and verify every file against its manifest",
                        description="Fetch <version>/<size>/<split>/ from the Hub, a mirror or a directory; "
                                    "every file is re-hashed against the source's manifest, bounded by its size, "
                                    "then the split is checked against the pinned release (verify's verdict); "
                                    "partial downloads resume.")
    dl.add_argument("--split", required=True, help="split name, e.g. test-id")
    dl.add_argument("--version", default="v1", help="dataset version, also the Hub revision (default: v1)")
    dl.add_argument("--size", default="mini", choices=["mini", "full"], help="default: mini")
    dl.add_argument("--out", type=Path, required=True, help="split directory to fill")
    dl.add_argument("--source", default="hf://scod-bench/scod-bench",
                    help="hf://OWNER/NAME (default hf://scod-bench/scod-bench), http(s)://mirror, a directory, or "
                         "'generate': make the split on this machine and verify it against the pinned release")
    dl.add_argument("--engine", choices=["local", "ray"], default="local", help="--source generate: as generate's")
    dl.add_argument("--workers", type=whole(0, 1024), default=None, help="--source generate: as generate's")
    dl.add_argument("--address", default=None, help="--source generate --engine ray: as generate's")
    dl.add_argument("--endpoint", default=None, help="Hugging Face Hub endpoint (default: $HF_ENDPOINT or the Hub)")
    dl.add_argument("--release", type=Path, default=None,
                    help="release file to check the split against (default: the package's splits/<version>/release.json)")
    dl.add_argument("--no-release-check", action="store_true",
                    help="check the files against the source's manifest.json only (for splits the release does "
                         "not pin; a split that is not the release is otherwise refused and removed)")
    dl.add_argument("--stall-timeout", type=float, default=60.0, metavar="S",
                    help="end a transfer that receives under 16 KiB in S seconds, keeping its .part for the next "
                         "run (default: 60)")
    dl.add_argument("--quiet", action="store_true", help="no progress bar")
    dl.set_defaults(func=cmd_download)

    vf = sub.add_parser("verify", help="compare a split directory with the pinned release (exit 0 only if identical)",
                        description="Compare SPLIT_DIR with splits/<version>/release.json: every shard "
                                    "byte-identical -> 'matches'. Otherwise the differing shards are decoded and "
                                    "their rows compared: ids, labels, masks and the experiment (must never "
                                    "differ; exit 1), pixels and pixel-count diagnostics (a different renderer; "
                                    "exit 3), or container bytes only (exit 3); the software and renderer "
                                    "recorded on each side are listed. A split of another size (generate --size N) "
                                    "is compared with the first N rows of the smallest pinned size that holds "
                                    "them (tuple i does not depend on the size).")
    vf.add_argument("split_dir", type=Path, help="a complete split directory (manifest.json, data/)")
    vf.add_argument("--release", type=Path, default=None,
                    help="release pin to compare with (default: the version's splits/<version>/release.json)")
    vf.add_argument("--reference", type=Path, default=None,
                    help="a copy of the release's split: measure the pixel differences row by row")
    vf.add_argument("--json", type=Path, default=None, help="also write the full report as JSON")
    vf.set_defaults(func=cmd_verify)

    pn = sub.add_parser("pin", help="pin generated split directories into the release file (maintainers)",
                        description="Add or replace, in splits/<version>/release.json, the entries of complete "
                                    "split directories: each shard's path, bytes, sha256, rows and per-row "
                                    "digests, the outcome counts and the software that generated them.")
    pn.add_argument("split_dirs", type=Path, nargs="+", help="complete split directories of one version")
    pn.add_argument("--release", type=Path, default=None, help="release file (default: the version's own)")
    pn.set_defaults(func=cmd_pin)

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
