"""Raw MCAP logs of SC-experiments, viewable in Foxglove (no simulator import).

Channels (JSON encoding, JSON-schema schemas):

* ``/obs1``, ``/obs2`` - ``foxglove.CompressedImage`` (format ``png``): final images;
* ``/mask1``, ``/mask2`` - ``foxglove.CompressedImage`` (format ``png``, 0/255 grey);
* ``/rollout1/joint_states``, ``/rollout2/joint_states`` - ``scod.JointState``: joint
  names and positions (rad or m) after every command and after settling;
* ``/actions`` - ``scod.Actions``: DOFs, sequence A (rad) and the permutation;
* ``/metadata`` - ``scod.Metadata``: tuple id, outcome, ambiguity, dataset version, seed.

Log time is simulated time: rollout 1 from 0 s, rollout 2 right after it.
"""

from __future__ import annotations

import base64
import json
import os
from pathlib import Path

import numpy as np

from scod_bench.core.png import encode_png
from scod_bench.core.tuples import SCTuple

_IMAGE_SCHEMA = {
    "type": "object", "title": "foxglove.CompressedImage",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"},
    },
}
_JOINTS_SCHEMA = {"type": "object", "title": "scod.JointState", "properties": {
    "time_s": {"type": "number"}, "names": {"type": "array", "items": {"type": "string"}},
    "positions": {"type": "array", "items": {"type": "number"}}}}
_ACTIONS_SCHEMA = {"type": "object", "title": "scod.Actions", "properties": {
    "dofs": {"type": "array", "items": {"type": "string"}},
    "actions": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}},
    "permutation": {"type": "array", "items": {"type": "integer"}}}}
_META_SCHEMA = {"type": "object", "title": "scod.Metadata", "properties": {
    "id": {"type": "string"}, "outcome": {"type": "string"}, "ambiguous": {"type": "boolean"},
    "version": {"type": "string"}, "seed": {"type": "integer"}}}


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def write_experiment_mcap(t: SCTuple, path: Path) -> Path:
    """Write one experiment's MCAP file (atomically); needs ``t.traces`` (run with record=True)."""
    from mcap.writer import Writer

    if t.traces is None:
        raise ValueError("tuple has no joint traces; run the experiment with record=True")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    end1 = t.traces[0][-1][0] if t.traces[0] else 0.0
    end2 = end1 + (t.traces[1][-1][0] if t.traces[1] else 0.0)
    with open(tmp, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="scod-bench")
        sid = {name: w.register_schema(name=name, encoding="jsonschema", data=json.dumps(schema).encode())
               for name, schema in (("foxglove.CompressedImage", _IMAGE_SCHEMA), ("scod.JointState", _JOINTS_SCHEMA),
                                    ("scod.Actions", _ACTIONS_SCHEMA), ("scod.Metadata", _META_SCHEMA))}

        def channel(topic, schema):
            return w.register_channel(topic=topic, message_encoding="json", schema_id=sid[schema])

        def put(ch, when, msg):
            w.add_message(channel_id=ch, log_time=_ns(when), publish_time=_ns(when), data=json.dumps(msg).encode())

        meta = t.meta
        put(channel("/metadata", "scod.Metadata"), 0.0, {
            "id": meta.get("id", ""), "outcome": t.outcome, "ambiguous": bool(meta.get("ambiguous", False)),
            "version": meta.get("version", ""), "seed": int(meta.get("seed", 0))})
        put(channel("/actions", "scod.Actions"), 0.0, {
            "dofs": meta.get("dofs", []), "actions": meta.get("actions", []), "permutation": meta.get("permutation", [])})
        for k, (offset, trace) in enumerate(((0.0, t.traces[0]), (end1, t.traces[1])), start=1):
            ch = channel(f"/rollout{k}/joint_states", "scod.JointState")
            for when, joints in trace:
                put(ch, offset + when, {"time_s": when, "names": list(joints), "positions": list(joints.values())})
        for topic, img, when in (("/obs1", t.obs1, end1), ("/obs2", t.obs2, end2),
                                 ("/mask1", t.mask1.astype(np.uint8) * 255, end1),
                                 ("/mask2", t.mask2.astype(np.uint8) * 255, end2)):
            sec, nsec = divmod(_ns(when), 10**9)
            put(channel(topic, "foxglove.CompressedImage"), when, {
                "timestamp": {"sec": sec, "nsec": nsec}, "frame_id": "head_camera",
                "data": base64.b64encode(encode_png(img)).decode("ascii"), "format": "png"})
        w.finish()
    os.replace(tmp, path)
    return path
