"""The PyTorch adapter yields training-ready tensors equal to the stored pixels."""

import datasets
import numpy as np
import torch

from scod_bench.data.torch_dataset import SCODDataset


def test_items_are_tensors_in_the_documented_layout(generated_split):
    ds = SCODDataset(generated_split)
    assert len(ds) == 4
    item = ds[3]
    assert item["obs1"].shape == (3, 128, 128) and item["obs1"].dtype == torch.float32
    assert 0.0 <= float(item["obs1"].min()) and float(item["obs1"].max()) <= 1.0
    assert item["masks"].shape == (2, 128, 128) and set(item["masks"].unique().tolist()) <= {0.0, 1.0}
    assert item["id"] == "v1/test-id/000003" and item["outcome"].dtype == torch.int64


def test_items_match_what_datasets_decodes(generated_split):
    ref = datasets.load_dataset(str(generated_split), split="test_id")
    ds = SCODDataset(generated_split)
    for i in (0, 2):
        want = np.asarray(ref[i]["obs2"].convert("RGB"))
        got = (ds[i]["obs2"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
        assert np.array_equal(got, want)
        assert np.array_equal(ds[i]["masks"][0].numpy() > 0, np.asarray(ref[i]["mask1"]) > 0)
        assert int(ds[i]["outcome"]) == ref[i]["outcome"]


def test_works_with_a_torch_dataloader(generated_split):
    loader = torch.utils.data.DataLoader(SCODDataset(generated_split), batch_size=2)
    batch = next(iter(loader))
    assert batch["obs1"].shape == (2, 3, 128, 128) and batch["masks"].shape == (2, 2, 128, 128)
