"""Property tests of the files strangers write: any leaderboard document or manifest either reads (and, for a
leaderboard, renders) or is refused with the module's own one-line error. Derandomized: the same examples
in every run."""

import copy
import json
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from scod_bench.data.download import DownloadRequest, check_manifest
from scod_bench.data.manifest import DownloadError, SplitError, read_manifest, split_files
from scod_bench.evaluation.leaderboard import LeaderboardError, load, render

ROOT = Path(__file__).resolve().parents[1]
BOARD = json.loads((ROOT / "leaderboard" / "leaderboard.json").read_text())
SMALL = dict(BOARD, entries=[e for e in BOARD["entries"] if e["kind"] == "evaluated"][:3]
             + [e for e in BOARD["entries"] if e["kind"] != "evaluated"][:1])
PROPERTY = settings(max_examples=200, deadline=None, derandomize=True, database=None)

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10 ** 6, 10 ** 6) | st.floats(allow_nan=True) | st.text(max_size=12),
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=8), kids, max_size=3),
    max_leaves=10)


def _paths(doc, prefix=()):
    """Every key path of a JSON document (lists by index)."""
    yield prefix
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        yield from _paths(v, prefix + (k,))


def _mutate(doc, path, value, delete):
    doc = copy.deepcopy(doc)
    if not path:
        return value
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    if delete and isinstance(parent, dict):
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    return doc


BOARD_PATHS = sorted(_paths(SMALL), key=repr)


@given(st.sampled_from(BOARD_PATHS), json_values, st.booleans())
@PROPERTY
def test_a_mutated_leaderboard_loads_and_renders_or_is_refused_in_one_line(tmp_path_factory, path, value, delete):
    f = tmp_path_factory.mktemp("board") / "leaderboard.json"
    f.write_text(json.dumps(_mutate(SMALL, path, value, delete), allow_nan=True))
    try:
        doc = load(f)
    except LeaderboardError as exc:
        assert "\n" not in str(exc) and str(f) in str(exc)
        return
    for fmt in ("md", "html"):
        try:
            render(doc, fmt, path=f)
        except LeaderboardError as exc:
            assert "\n" not in str(exc)


@given(st.binary(max_size=80))
@PROPERTY
def test_any_bytes_as_a_leaderboard_are_refused_in_one_line(tmp_path_factory, raw):
    f = tmp_path_factory.mktemp("board") / "leaderboard.json"
    f.write_bytes(raw)
    try:
        load(f)
    except LeaderboardError as exc:
        assert "\n" not in str(exc)


MANIFEST = {"dataset": "scod-bench", "version": "v1", "split": "test-id", "size_name": "mini",
            "files": [{"path": "data/test-id-00000-of-00001.parquet", "bytes": 10, "sha256": "0" * 64}]}
MANIFEST_PATHS = sorted(_paths(MANIFEST), key=repr)
paths_like = st.sampled_from(["data/a.parquet", "data/", "data", "../x.parquet", "/etc/passwd", "data/../a.parquet",
                              "data/a/b.parquet", "data\\a.parquet", "", "data/.parquet", "data/a.parquet/"]) \
    | st.text(max_size=20)


@given(st.sampled_from(MANIFEST_PATHS), json_values | paths_like, st.booleans())
@PROPERTY
def test_a_mutated_manifest_reads_inside_its_split_or_is_refused(tmp_path_factory, path, value, delete):
    split = tmp_path_factory.mktemp("split")
    (split / "data").mkdir()
    (split / "data" / "test-id-00000-of-00001.parquet").write_bytes(b"0" * 10)
    doc = _mutate(MANIFEST, path, value, delete)
    (split / "manifest.json").write_text(json.dumps(doc, allow_nan=True))
    try:
        files = split_files(split, read_manifest(split))
    except SplitError as exc:
        assert "\n" not in str(exc)
    else:
        assert all(p.parent == (split / "data").resolve() for p in files)
    out = tmp_path_factory.mktemp("dl")
    try:
        from scod_bench.data.manifest import check_manifest_doc

        entries = check_manifest(check_manifest_doc(doc, "m"), DownloadRequest("test-id", "v1", "mini", out), out)
    except (SplitError, DownloadError) as exc:
        assert "\n" not in str(exc)
    else:
        assert all(dest.parent == (out / "data").resolve() for dest, _ in entries)
