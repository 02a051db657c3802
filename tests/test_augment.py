"""Training-time augmentation keeps each pair consistent and is a pure function of (seed, step)."""

import pytest
import torch
import torch.nn.functional as F

from scod_bench.core.errors import ConfigError
from scod_bench.models.augment import Augment, presence_loss, soft_dice_loss
from scod_bench.models.diff_unet import DiffUNet
from scod_bench.models.train import make_train_config


def _batch(b: int = 6, size: int = 32):
    g = torch.Generator().manual_seed(1)
    obs1 = torch.rand(b, 3, size, size, generator=g)
    obs2 = obs1.clone()
    masks = torch.zeros(b, 2, size, size)
    obs2[:, :, 8:14, 8:14] = 1.0  # something appears in obs2 only
    masks[:, 1, 8:14, 8:14] = 1
    return obs1, obs2, masks


def test_order_swap_swaps_the_mask_channels_with_the_images():
    obs1, obs2, masks = _batch()
    a, b, m = Augment(swap_order=True)(obs1, obs2, masks, seed=0, step=3)
    swapped = (a != obs1).flatten(1).any(1)
    assert 0 < int(swapped.sum()) < len(swapped)
    for i in range(len(a)):
        src_obs2, src_m = (obs1[i], masks[i].flip(0)) if swapped[i] else (obs2[i], masks[i])
        assert torch.equal(b[i], src_obs2) and torch.equal(m[i], src_m)


def test_a_flip_mirrors_images_and_masks_together():
    obs1, obs2, masks = _batch()
    a, b, m = Augment(hflip=True)(obs1, obs2, masks, seed=0, step=0)
    for i in range(len(a)):
        flipped = not torch.equal(a[i], obs1[i])
        assert torch.equal(m[i], masks[i].flip(-1) if flipped else masks[i])
        assert torch.equal(b[i], obs2[i].flip(-1) if flipped else obs2[i])


def test_a_zoom_out_shrinks_objects_and_keeps_all_ones_masks_all_ones():
    obs1, obs2, masks = _batch()
    masks[0] = 1  # a "different" tuple
    _, _, m = Augment(zoom_out=1.0, zoom_prob=1.0)(obs1, obs2, masks, seed=0, step=0)
    assert m[0].min() == 1
    areas, before = m[1:, 1].sum((1, 2)), masks[1:, 1].sum((1, 2))
    assert (areas <= before).all() and areas.sum() < 0.9 * before.sum()
    assert set(m.unique().tolist()) <= {0.0, 1.0}


def test_photometric_changes_both_images_alike_and_stays_in_range():
    obs1, obs2, masks = _batch()
    a, b, m = Augment(photometric=1.0)(obs1, obs2, masks, seed=0, step=0)
    assert a.min() >= 0 and a.max() <= 1 and torch.equal(m, masks)
    assert (a - obs1).abs().mean() > 0.02
    outside = torch.ones(32, 32, dtype=torch.bool)
    outside[8:14, 8:14] = False
    assert (a - b).abs()[:, :, outside].mean() < 0.03  # same transform on both; only the noise differs


def test_the_same_seed_and_step_give_the_same_batch():
    aug = Augment(photometric=0.5, hflip=True, swap_order=True, zoom_out=0.5)
    x = _batch()
    first, again, other = aug(*x, seed=7, step=11), aug(*x, seed=7, step=11), aug(*x, seed=7, step=12)
    assert all(torch.equal(p, q) for p, q in zip(first, again))
    assert not all(torch.equal(p, q) for p, q in zip(first, other))


def test_soft_dice_rewards_finding_a_small_object():
    masks = torch.zeros(1, 1, 64, 64)
    masks[..., 30:34, 30:34] = 1  # 16 px
    found = torch.where(masks > 0, 8.0, -8.0)
    missed = torch.full_like(masks, -8.0)
    assert soft_dice_loss(found, masks) < 0.05 < 0.9 < soft_dice_loss(missed, masks)


def test_presence_term_is_pushed_by_a_spurious_blob_on_an_empty_target_and_by_a_missed_object():
    empty = torch.zeros(1, 1, 64, 64)
    blob = torch.full_like(empty, -8.0)
    blob[..., 10:20, 10:20] = 4.0  # 100 spurious px on an identical pair
    clean = torch.full_like(empty, -8.0)
    assert presence_loss(clean, empty) < 0.01 < 1.0 < presence_loss(blob, empty)
    # per-pixel BCE barely sees the same blob: it is 2.4 % of the image
    assert F.binary_cross_entropy_with_logits(blob, empty) < 0.2
    obj = torch.zeros_like(empty)
    obj[..., 30:34, 30:34] = 1
    assert presence_loss(clean, obj) > 5.0 > 0.01 > presence_loss(torch.where(obj > 0, 8.0, -8.0), obj)


def test_presence_gradient_lowers_only_the_most_confident_pixels_of_an_empty_mask():
    logits = torch.full((1, 1, 16, 16), -8.0)
    logits[0, 0, 0, :6] = torch.tensor([5.0, 4.0, 3.0, 2.0, 1.0, 0.5])
    logits.requires_grad_(True)
    presence_loss(logits, torch.zeros(1, 1, 16, 16), topk=4).backward()
    g = logits.grad[0, 0]
    assert (g[0, :4] > 0).all() and g.abs().sum() == g[0, :4].abs().sum()


def test_out_of_range_recipe_options_are_refused():
    with pytest.raises(ConfigError, match="zoom_out"):
        make_train_config(DiffUNet, {"zoom_out": 3.0})
    with pytest.raises(ConfigError, match="presence_topk"):
        make_train_config(DiffUNet, {"presence_weight": 1.0, "presence_topk": 0})
    with pytest.raises(ConfigError, match="photometric"):
        make_train_config(DiffUNet, {"photometric": -0.1})


def test_diff_unet_swaps_its_outputs_exactly_when_the_inputs_are_swapped():
    torch.manual_seed(0)
    model = DiffUNet(DiffUNet.Config(width=8, depth=3)).eval()
    a, b, _ = _batch(2)
    with torch.no_grad():
        assert torch.equal(model(a, b).flip(1), model(b, a))
