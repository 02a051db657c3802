"""Publish a generated split where ``scod-bench download`` can fetch it (no simulator import).

Destinations (``--to``):

* a local directory ROOT: the split is copied to ``ROOT/<version>/<size>/<split>/``
  (serve ROOT with any static HTTP server and it is a download mirror);
* ``hf://OWNER/NAME`` (or ``--repo-id OWNER/NAME``): the Hugging Face Hub dataset
  repo, uploaded to the same path on ``main``; then the tag named after the
  dataset version (the revision ``download`` pins) is moved to that commit.
  ``endpoint`` or ``$HF_ENDPOINT`` selects another Hub server, the token comes
  from ``$HF_TOKEN`` or the Hub client's login.

Every file is verified against the manifest before anything is published. The destination is built only
from validated names (a version such as ``v1`` or ``v1+res256``, ``mini`` or ``full``, a split name: no
separators, nothing that leaves ``--to``); a symbolic link on the way to it, or inside it, is refused; an
existing split there is replaced only with ``overwrite`` (moved aside, the new copy renamed in, the old one
removed last), and a folder there that is not a published split is never replaced.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from scod_bench.core.errors import ScodError

from .manifest import DownloadError, SplitError, read_manifest, safe_member, verify_file
from .split_format import CARD, DATA_DIR, MANIFEST, SPLIT_NAME, VERSION_NAME

PUBLISHED = (MANIFEST, CARD)


class PublishError(ScodError):
    """A split that cannot be published as it is, or a destination that refuses it."""


@dataclass(frozen=True)
class PublishRequest:
    """What to publish and where."""

    split_dir: Path
    to: str
    endpoint: str | None = None
    overwrite: bool = False
    version: str | None = None
    """If given, the split's dataset version must be this one."""


def _checked_manifest(split_dir: Path) -> tuple[dict[str, Any], list[Path]]:
    if not (split_dir / MANIFEST).is_file():
        raise PublishError(f"{split_dir} has no manifest.json; finish it with scod-bench generate first")
    try:
        manifest = read_manifest(split_dir)
    except SplitError as exc:
        raise PublishError(str(exc)) from None
    if manifest.get("size_name") not in ("mini", "full"):
        raise PublishError(f"{split_dir} is a custom size ({str(manifest.get('size'))[:40]} tuples); only mini and "
                           "full splits are published (download fetches <version>/<mini|full>/<split>)")
    for key, pattern in (("version", VERSION_NAME), ("split", SPLIT_NAME)):
        value = manifest.get(key)
        if not (isinstance(value, str) and pattern.fullmatch(value)):
            raise PublishError(f"{split_dir}/manifest.json names its {key} {str(value)[:80]!r}, not a release name "
                               f"such as {'v1' if key == 'version' else 'test-id'}; generate the split again")
    files = []
    for entry in manifest["files"]:
        try:
            path = safe_member(split_dir, entry["path"])
        except DownloadError as exc:
            raise PublishError(str(exc)) from None
        if not path.is_file():
            raise PublishError(f"{path} is listed in the manifest but missing")
        problem = verify_file(path, entry)
        if problem:
            raise PublishError(f"{path}: {problem}; regenerate the split before publishing")
        files.append(path)
    if not (split_dir / "README.md").is_file():
        raise PublishError(f"{split_dir} has no README.md dataset card; finish it with scod-bench generate first")
    return manifest, files


def relative_root(manifest: dict[str, Any]) -> str:
    return f"{manifest['version']}/{manifest['size_name']}/{manifest['split']}"


def _no_links_to(root: Path, dest: Path) -> None:
    """Refuse a symbolic link at ``root`` or at any folder or file between it and ``dest``, or inside ``dest``."""
    at = root
    for part in (Path(),) + tuple(Path(p) for p in dest.relative_to(root).parts):
        at = at / part
        if at.is_symlink():
            raise PublishError(f"{at} is a symbolic link inside the mirror; publish writes no file through a link "
                               "(remove it, or publish to another --to)")
    if dest.is_dir():
        for p in dest.rglob("*"):
            if p.is_symlink():
                raise PublishError(f"{p} is a symbolic link inside the mirror; publish writes no file through a "
                                   "link (remove it, or publish to another --to)")


def _same_split(dest: Path, manifest: dict[str, Any]) -> bool | None:
    """True: ``dest`` holds this split; False: another published split; None: not a published split."""
    try:
        return read_manifest(dest).get("files") == manifest["files"]
    except SplitError:
        return None


def _publish_local(req: PublishRequest, manifest: dict[str, Any], files: list[Path]) -> Path:
    root = Path(req.to)
    if root.exists() and not root.is_dir():
        raise PublishError(f"--to {root} is a file; give a mirror directory")
    dest = root / relative_root(manifest)
    _no_links_to(root, dest)
    if dest.exists():
        same = _same_split(dest, manifest)
        if same:
            return dest  # the same split is already there
        if same is None:
            raise PublishError(f"{dest} exists and is not a published split (no readable manifest.json); it is left "
                               "as it is: remove it yourself or publish to another --to")
        if not req.overwrite:
            raise PublishError(f"{dest} already holds a different split; pass --overwrite to replace it")
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(f".{dest.name}.{os.getpid()}.tmp")
    aside = dest.with_name(f".{dest.name}.{os.getpid()}.old")
    try:
        for path in files + [req.split_dir / n for n in PUBLISHED]:
            target = tmp / path.relative_to(req.split_dir)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, target)
        if dest.exists():
            os.replace(dest, aside)
        os.replace(tmp, dest)
    except OSError as exc:
        if aside.exists() and not dest.exists():
            os.replace(aside, dest)
        raise PublishError(f"cannot write {dest} ({exc.strerror or exc}); nothing was published") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.rmtree(aside, ignore_errors=True)
    return dest


def _publish_hub(req: PublishRequest, manifest: dict[str, Any]) -> str:
    from huggingface_hub import HfApi

    repo_id = req.to[len("hf://"):].strip("/")
    if repo_id.count("/") != 1:
        raise PublishError(f"--to {req.to}: expected hf://OWNER/NAME")
    api = HfApi(endpoint=req.endpoint)
    version = manifest["version"]
    try:
        api.create_repo(repo_id, repo_type="dataset", exist_ok=True)
        commit = api.upload_folder(folder_path=str(req.split_dir), path_in_repo=relative_root(manifest),
                                   repo_id=repo_id, repo_type="dataset",
                                   allow_patterns=[MANIFEST, CARD, f"{DATA_DIR}/*.parquet"],
                                   commit_message=f"scod-bench publish {relative_root(manifest)}")
        if version in {t.name for t in api.list_repo_refs(repo_id, repo_type="dataset").tags}:
            api.delete_tag(repo_id, tag=version, repo_type="dataset")
        api.create_tag(repo_id, tag=version, revision=commit.oid, repo_type="dataset",
                       tag_message=f"scod-bench {version}: {relative_root(manifest)} and earlier splits")
    except Exception as exc:  # the Hub client raises many types (HTTP, auth, offline)
        raise PublishError(f"upload to {req.to} failed: {exc}") from exc
    return f"{req.to}@{version}/{relative_root(manifest)}"


def publish_split(req: PublishRequest) -> str:
    """Verify and publish; returns where the split now is."""
    req = replace(req, split_dir=Path(req.split_dir).resolve())
    manifest, files = _checked_manifest(req.split_dir)
    if req.version is not None and manifest["version"] != req.version:
        raise PublishError(f"{req.split_dir} is dataset version {manifest['version']}, not --version {req.version}")
    if req.to.startswith("hf://"):
        return _publish_hub(req, manifest)
    if "://" in req.to:
        raise PublishError(f"--to {req.to}: publish writes to a directory or hf://OWNER/NAME (an HTTP mirror is "
                           "a published directory served by a web server)")
    return str(_publish_local(req, manifest, files))
