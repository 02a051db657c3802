"""``scod-bench generate``, ``download`` and ``publish``: build, fetch and share versioned splits."""

from __future__ import annotations

import argparse
from pathlib import Path

from scod_bench.core.errors import ScodError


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
    from scod_bench.data.download import DownloadRequest, download_split

    req = DownloadRequest(args.split, args.version, args.size, args.out, args.source, args.endpoint)
    res = download_split(req, progress=not args.quiet)
    print(f"{res['out']}: {res['files']} file(s) verified against manifest.json ({res['reused']} already present)")
    return 0


def cmd_publish(args) -> int:
    from scod_bench.data.publish import PublishRequest, publish_split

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
