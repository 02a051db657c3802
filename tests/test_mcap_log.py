"""MCAP logs: read back with the mcap reader; topics, counts and pixels match the tuple."""

import base64
import json
import subprocess
import sys

import cv2
import numpy as np
from mcap.reader import make_reader

TOPICS = {"/obs1", "/obs2", "/mask1", "/mask2", "/rollout1/joint_states", "/rollout2/joint_states",
          "/actions", "/metadata"}


def test_experiment_mcap_has_every_topic_and_the_tuples_pixels(tmp_path):
    out = tmp_path / "exp"
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "experiment", "--seed", "2", "--record-mcap",
                        "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    counts, images, schemas = {}, {}, {}
    with open(out / "experiment.mcap", "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            schemas[channel.topic] = schema.name
            msg = json.loads(message.data)
            if "data" in msg:
                png = base64.b64decode(msg["data"])
                images[channel.topic] = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED)
            if channel.topic == "/metadata":
                meta = msg
    assert set(counts) == TOPICS
    assert counts["/rollout1/joint_states"] == counts["/rollout2/joint_states"] == 21  # 20 commands + settled
    assert schemas["/obs1"] == "foxglove.CompressedImage"
    for k in (1, 2):
        assert np.array_equal(images[f"/obs{k}"], cv2.imread(str(out / f"obs{k}.png")))
        stored = cv2.imread(str(out / f"mask{k}.png"), cv2.IMREAD_GRAYSCALE) > 0
        assert np.array_equal(images[f"/mask{k}"] > 0, stored)
    assert meta["outcome"] == json.loads((out / "meta.json").read_text())["outcome"]
