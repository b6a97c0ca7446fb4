"""Policy building blocks against direct computations: the spatial softmax, the DLML likelihood
(bin by bin, normalised over the 256 bins), its sampler, the packed GRU policy (padding never
matters; step-by-step rollout equals the packed forward), and the tile encoder with FiLM."""

from __future__ import annotations

import math

import pytest
import torch

from nlgoals.models import (
    CLIPT,
    CBCPolicy,
    CLIPTConfig,
    DiscreteActor,
    DLMLActor,
    PolicyConfig,
    SpatialSoftmax,
    TileEncoder,
    VisionEncoder,
    contrastive_loss,
    dlml_log_prob,
    pack_targets,
    rcbc_spec,
)

torch.manual_seed(0)


def test_spatial_softmax_is_the_expected_coordinate_per_channel():
    x = torch.randn(2, 3, 5, 7)
    out = SpatialSoftmax()(x)
    assert out.shape == (2, 6)
    for b in range(2):
        for c in range(3):
            p = torch.softmax(x[b, c].flatten(), 0).reshape(5, 7)
            rows = sum(p[i, j] * (-1 + 2 * i / 4) for i in range(5) for j in range(7))
            cols = sum(p[i, j] * (-1 + 2 * j / 6) for i in range(5) for j in range(7))
            assert torch.allclose(out[b, 2 * c], rows, atol=1e-6) and torch.allclose(out[b, 2 * c + 1], cols, atol=1e-6)


def test_vision_encoder_shapes_follow_the_thesis_network():
    enc = VisionEncoder()
    assert enc.convs(torch.zeros(1, 3, 224, 224)).shape == (1, 64, 24, 24)
    assert enc.convs(torch.zeros(1, 3, 64, 64)).shape == (1, 64, 4, 4)
    out = enc(torch.randn(5, 3, 64, 64))
    assert out.shape == (5, 64)
    assert torch.allclose(out.mean(-1), torch.zeros(5), atol=1e-5)  # LayerNorm
    with pytest.raises(ValueError, match="too small"):
        enc(torch.zeros(1, 3, 32, 32))


def logistic_cdf(x, mu, s):
    return 1 / (1 + math.exp(-(x - mu) / s))


def direct_bin_prob(y, means, log_scales, logits, bins=256):
    """P(bin of y) for one action dim, from the logistic CDFs directly."""
    eps = 1 / (bins - 1)
    w = torch.softmax(logits, 0).tolist()
    total = 0.0
    for k, wk in enumerate(w):
        mu, s = float(means[k]), math.exp(float(log_scales[k]))
        upper = 1.0 if y > 1 - 1e-3 else logistic_cdf(y + eps, mu, s)
        lower = 0.0 if y < -1 + 1e-3 else logistic_cdf(y - eps, mu, s)
        mass = upper - lower
        if mass <= 1e-5 and -1 + 1e-3 <= y <= 1 - 1e-3:
            # Too little mass for float precision: the density at the bin centre times the bin width.
            z = (y - mu) / s
            mass = math.exp(-z) / (s * (1 + math.exp(-z)) ** 2) * 2 * eps
        total += wk * mass
    return total


def test_dlml_log_prob_equals_the_direct_bin_probabilities():
    p, d, k = 6, 3, 4
    means = torch.rand(p, d, k, dtype=torch.float64) * 2 - 1
    log_scales = torch.rand(p, d, k, dtype=torch.float64) * 3 - 4
    logits = torch.randn(p, d, k, dtype=torch.float64)
    grid = torch.linspace(-1, 1, 256, dtype=torch.float64)
    y = grid[torch.randint(0, 256, (p, d))]
    y[0, 0], y[1, 1] = -1.0, 1.0  # both edge bins
    lp = dlml_log_prob(y, means, log_scales, logits)
    for i in range(p):
        direct = sum(
            math.log(direct_bin_prob(float(y[i, j]), means[i, j], log_scales[i, j], logits[i, j])) for j in range(d)
        )
        assert lp[i].item() == pytest.approx(direct, rel=1e-9)


def test_dlml_bin_probabilities_sum_to_one():
    means = torch.tensor([[[0.3, -0.8]]], dtype=torch.float64)
    log_scales = torch.tensor([[[-3.0, -2.0]]], dtype=torch.float64)
    logits = torch.tensor([[[0.5, -0.2]]], dtype=torch.float64)
    grid = torch.linspace(-1, 1, 256, dtype=torch.float64)
    lp = torch.stack(
        [dlml_log_prob(torch.tensor([[v]], dtype=torch.float64), means, log_scales, logits)[0] for v in grid]
    )
    # Exactly 1 but for the far bins whose tiny masses (< 1e-5) are approximated by densities.
    assert lp.exp().sum().item() == pytest.approx(1.0, abs=1e-6)


def test_dlml_fallback_uses_the_bin_count_and_log_scales_are_clamped():
    # A far-away target under a sharp component: its bin mass underflows, so the density fallback applies.
    y = torch.tensor([[0.9]], dtype=torch.float64)
    means, logits = torch.tensor([[[-0.9]]], dtype=torch.float64), torch.zeros(1, 1, 1, dtype=torch.float64)
    s = torch.tensor([[[-3.0]]], dtype=torch.float64)
    mid = (y - means[..., 0]) * math.exp(3.0)
    expected = (mid + 3.0 - 2 * torch.nn.functional.softplus(mid) - math.log(127.5)).item()
    assert dlml_log_prob(y, means, s, logits).item() == pytest.approx(expected, rel=1e-9)
    tiny = torch.tensor([[[-20.0]]], dtype=torch.float64)
    clamped = torch.tensor([[[-7.0]]], dtype=torch.float64)
    assert dlml_log_prob(y, means, tiny, logits).item() == dlml_log_prob(y, means, clamped, logits).item()


def test_dlml_samples_pick_components_by_weight_and_stay_in_bounds():
    actor = DLMLActor(4, action_dim=2, num_mixtures=2)
    n = 20000
    means = torch.tensor([[-0.5, 0.5], [0.95, 0.95]]).expand(n, 2, 2)
    log_scales = torch.full((n, 2, 2), -6.0)
    logits = torch.tensor([[math.log(0.25), math.log(0.75)], [0.0, 0.0]]).expand(n, 2, 2)
    g = torch.Generator().manual_seed(1)
    a = actor.act((means, log_scales, logits), generator=g)
    assert a.shape == (n, 2) and a.min() >= -1 and a.max() <= 1
    share_high = (a[:, 0] > 0).float().mean().item()
    assert share_high == pytest.approx(0.75, abs=0.02)
    assert (a[:, 0] - torch.where(a[:, 0] > 0, 0.5, -0.5)).abs().max() < 0.05
    wide = actor.act((means, torch.full((n, 2, 2), 1.0), logits), generator=g)
    assert wide.min() >= -1 and wide.max() <= 1 and (wide == 1).any()


def test_discrete_actor_and_rcbc_spec():
    actor = DiscreteActor(16)
    out = actor(torch.randn(9, 16))
    assert out.shape == (9, 7) and actor.act(out).shape == (9,)
    spec = rcbc_spec(torch.tensor([0.5, 0.9]), torch.tensor([2, 0]), 6)
    assert spec.tolist() == [[0, 0, 0.5, 0, 0, 0], [pytest.approx(0.9), 0, 0, 0, 0, 0]]


def small_policy(actor="discrete"):
    return CBCPolicy(PolicyConfig(spec_dim=6, hidden_dim=32, actor=actor, num_actions=7 if actor == "discrete" else 3))


def test_padding_never_contributes_to_the_loss_or_the_gradients():
    policy = small_policy()
    b, s = 3, 5
    lens = torch.tensor([5, 2, 3])
    frames = torch.randn(b, s, 3, 40, 40)
    proprio = torch.randint(0, 4, (b, s, 1))
    actions = torch.randint(0, 7, (b, s))
    spec = torch.randn(b, 6)

    def loss_and_grads(frames, proprio, actions):
        policy.zero_grad()
        loss = policy.loss(policy(frames, proprio, spec, lens), actions, lens)
        loss.backward()
        return loss.item(), [p.grad.clone() for p in policy.parameters() if p.grad is not None]

    base, grads = loss_and_grads(frames, proprio, actions)
    f2, p2, a2 = frames.clone(), proprio.clone(), actions.clone()
    for i, n in enumerate(lens.tolist()):
        f2[i, n:] = torch.randn_like(f2[i, n:]) * 100
        p2[i, n:] = 3
        a2[i, n:] = (a2[i, n:] + 1) % 7
    other, grads2 = loss_and_grads(f2, p2, a2)
    assert other == base
    assert all(torch.equal(g, h) for g, h in zip(grads, grads2, strict=True))
    assert policy(frames, proprio, spec, lens).shape == (int(lens.sum()), 7)


def test_step_by_step_rollout_equals_the_packed_forward_and_resets_per_env():
    policy = small_policy("dlml").eval()
    b, s = 2, 4
    lens = torch.tensor([4, 3])
    frames, proprio, spec = torch.randn(b, s, 3, 40, 40), torch.randn(b, s, 1), torch.randn(b, 6)
    with torch.no_grad():
        packed_means = policy(frames, proprio, spec, lens)[0]
        targets = pack_targets(torch.arange(b * s).reshape(b, s), lens)  # which (episode, step) each row is
        policy.reset()
        steps = [policy.step(frames[:, t], proprio[:, t], spec)[0] for t in range(s)]
        for row, id_ in enumerate(targets.tolist()):
            i, t = divmod(id_, s)
            assert torch.allclose(packed_means[row], steps[t][i], atol=1e-5)
        # Resetting env 1 only: its next step restarts from zero state, env 0's continues.
        policy.reset()
        policy.step(frames[:, 0], proprio[:, 0], spec)
        policy.reset(torch.tensor([False, True]))
        second = policy.step(frames[:, 1], proprio[:, 1], spec)[0]
        policy.reset()
        fresh = policy.step(frames[:, 1], proprio[:, 1], spec)[0]
    assert torch.allclose(second[0], steps[1][0], atol=1e-5)
    assert torch.allclose(second[1], fresh[1], atol=1e-5)
    with pytest.raises(ValueError, match="seq_lens"):
        policy(frames, proprio, spec, torch.tensor([5, 1]))
    with pytest.raises(ValueError, match="actor"):
        CBCPolicy(PolicyConfig(actor="continuous"))


def test_spec_sphere_makes_the_policy_see_only_the_goals_direction():
    torch.manual_seed(0)
    frames, proprio, lens = torch.randn(2, 3, 3, 40, 40), torch.randn(2, 3, 1), torch.tensor([3, 2])
    spec = torch.randn(2, 6) * 0.01  # the scale of our CLIPT heads' outputs
    sphere = CBCPolicy(PolicyConfig(spec_dim=6, hidden_dim=32, actor="dlml", num_actions=3, spec_sphere=True)).eval()
    raw = CBCPolicy(PolicyConfig(spec_dim=6, hidden_dim=32, actor="dlml", num_actions=3)).eval()
    raw.load_state_dict(sphere.state_dict())
    with torch.no_grad():
        small, large = sphere(frames, proprio, spec, lens)[0], sphere(frames, proprio, spec * 80, lens)[0]
        assert torch.allclose(small, large, atol=1e-5)  # only the direction matters
        assert not torch.allclose(raw(frames, proprio, spec, lens)[0], raw(frames, proprio, spec * 80, lens)[0])
        # On the sphere the goal carries sqrt(d) of norm: flipping it moves the outputs far more
        # than it does with the raw 0.01-scale vector.
        moved = (sphere(frames, proprio, -spec, lens)[0] - small).abs().mean()
        raw_moved = (raw(frames, proprio, -spec, lens)[0] - raw(frames, proprio, spec, lens)[0]).abs().mean()
        assert moved > 10 * raw_moved
        zero = sphere(frames, proprio, torch.zeros_like(spec), lens)[0]
        assert torch.isfinite(zero).all()  # a zero goal stays zero rather than NaN
        stepped = sphere.step(frames[:, 0], proprio[:, 0], spec * 80)[0]
        assert torch.allclose(stepped[0], small[0], atol=1e-5)  # rollouts normalise the same way


def test_the_tile_encoder_sees_one_vector_per_cell_and_film_lets_the_goal_choose_what_it_keeps():
    torch.manual_seed(0)
    enc = TileEncoder(8, out_dim=16, channels=8, blocks=2, spec_dim=4)
    frames = torch.randn(3, 3, 64, 48)
    assert enc.feature_map(frames, torch.randn(3, 4)).shape == (3, 8, 8, 6)  # 8 x 6 tiles
    # A pixel change inside one tile changes only that cell's embedding.
    other = frames.clone()
    other[:, :, 9, 17] += 1.0  # tile (row 1, column 2)
    a, b = enc.embed(frames), enc.embed(other)
    changed = (a - b).abs().sum(dim=(0, 1)) > 0
    assert changed.nonzero().tolist() == [[1, 2]]
    # FiLM starts as the identity on the spec (zero gamma and beta): the goal matters only once learned.
    s1, s2 = torch.randn(3, 4), torch.randn(3, 4)
    assert torch.equal(enc(frames, s1), enc(frames, s2))
    for block in enc.blocks:
        torch.nn.init.normal_(block.film.weight)
    assert not torch.allclose(enc(frames, s1), enc(frames, s2))
    with pytest.raises(ValueError, match="whole 8-pixel tiles"):
        enc(torch.randn(1, 3, 60, 64), s1[:1])
    with pytest.raises(ValueError, match="needs the specification"):
        enc(frames, None)
    unconditioned = TileEncoder(8, out_dim=16, channels=8, blocks=1)
    assert unconditioned(frames).shape == (3, 16)


def test_the_tile_encoder_normalises_uint8_frames_inside_its_first_convolution():
    from nlgoals.frames import normalise

    torch.manual_seed(0)
    enc = TileEncoder(8, out_dim=16, channels=8, blocks=2, spec_dim=4)
    for block in enc.blocks:
        torch.nn.init.normal_(block.film.weight, std=0.3)
    raw = torch.randint(0, 256, (5, 64, 64, 3), dtype=torch.uint8).permute(0, 3, 1, 2)  # NHWC memory
    spec = torch.randn(5, 4)
    folded, plain = enc(raw, spec), enc(normalise(raw), spec)
    assert torch.allclose(folded, plain, atol=1e-4), (folded - plain).abs().max()
    # Gradients reach the first convolution's weight and bias through the fold, alike.
    grads = []
    for x in (raw, normalise(raw)):
        enc.zero_grad()
        enc(x, spec).square().sum().backward()
        grads.append((enc.embed.weight.grad.clone(), enc.embed.bias.grad.clone()))
    assert all(torch.allclose(a, b, rtol=1e-3, atol=1e-4) for a, b in zip(*grads, strict=True))


@pytest.mark.parametrize("encoder", ["tiles", "thesis"])
def test_a_film_policy_steps_as_it_trains_and_its_perception_depends_on_the_goal(encoder):
    torch.manual_seed(0)
    cfg = PolicyConfig(spec_dim=5, hidden_dim=16, perception_dim=8, encoder=encoder, tile_pixels=8, film=True)
    policy = CBCPolicy(cfg).eval()
    for block in policy.vision.blocks:
        torch.nn.init.normal_(block.film.weight, std=0.3)
    b, s = 2, 3
    frames = torch.randint(0, 256, (b, s, 3, 64, 64), dtype=torch.uint8)
    proprio, spec, lens = torch.randn(b, s, 1), torch.randn(b, 5), torch.tensor([3, 2])
    with torch.no_grad():
        packed = policy(frames, proprio, spec, lens)
        policy.reset()
        steps = [policy.step(frames[:, t], proprio[:, t], spec) for t in range(s)]
        rows = pack_targets(torch.arange(b * s).reshape(b, s), lens).tolist()
        for row, id_ in enumerate(rows):
            i, t = divmod(id_, s)
            assert torch.allclose(packed[row], steps[t][i], atol=1e-5)
        seen = policy.perceive(frames[:, 0], spec)
        assert seen["keypoints"].shape == (b, 128 if encoder == "thesis" else 64) and seen["features"].shape == (b, 8)
        assert not torch.allclose(seen["keypoints"], policy.perceive(frames[:, 0], -spec)["keypoints"])
    with pytest.raises(ValueError, match="encoder must be"):
        CBCPolicy(PolicyConfig(encoder="resnet"))


def test_contrastive_loss_is_the_symmetric_cross_entropy_of_scaled_cosines():
    v, t = torch.randn(5, 8, dtype=torch.float64), torch.randn(5, 8, dtype=torch.float64)
    scale = torch.tensor(3.0, dtype=torch.float64)
    cos = torch.tensor([[torch.nn.functional.cosine_similarity(v[i], t[j], dim=0) for j in range(5)] for i in range(5)])
    logits = 3.0 * cos
    rows = -sum(torch.log_softmax(logits[i], 0)[i] for i in range(5)) / 5
    cols = -sum(torch.log_softmax(logits[:, j], 0)[j] for j in range(5)) / 5
    assert contrastive_loss(v, t, scale).item() == pytest.approx(0.5 * (rows + cols).item(), rel=1e-12)
    assert contrastive_loss(v, t, scale).item() == pytest.approx(contrastive_loss(t, v, scale).item(), rel=1e-12)
    assert contrastive_loss(v, v * 2, torch.tensor(100.0, dtype=torch.float64)).item() < 1e-6


def test_clipt_phases_heads_order_and_temperature():
    from nlgoals.models.clipt import INIT_LOGIT_SCALE, MAX_LOGIT_SCALE

    u = 16
    start, end, text = torch.randn(4, u), torch.randn(4, u), torch.randn(4, u)
    one = CLIPT(CLIPTConfig(emb_dim=u))
    assert torch.equal(one.textual(text, start), text)  # phase 1: the backbone's text feature
    assert one.visual(start, end).shape == (4, u)
    assert one.scale().item() == pytest.approx(1 / 0.07, rel=1e-6)
    two = CLIPT(CLIPTConfig(emb_dim=u, contextualize_text=True))
    two.visual_head.load_state_dict(one.visual_head.state_dict())
    two.freeze_visual()
    two.loss(start, end, text).backward()
    assert all(p.grad is None for p in two.visual_head.parameters())
    assert all(p.grad is not None for p in two.textual_head.parameters()) and two.temperature.grad is not None
    # The thesis' order [start ; text] and the reference's [text ; start] differ by a swapped input.
    ref = CLIPT(CLIPTConfig(emb_dim=u, contextualize_text=True, text_first=True))
    ref.textual_head.load_state_dict(two.textual_head.state_dict())
    assert torch.allclose(ref.textual(text, start), two.textual(start, text))
    compat = CLIPT(CLIPTConfig(emb_dim=u, exp_temperature=False))
    assert compat.scale().item() == pytest.approx(INIT_LOGIT_SCALE)
    with torch.no_grad():
        compat.temperature.fill_(-1.0)
        one.temperature.fill_(9.0)
    compat.after_step()
    one.after_step()
    assert compat.temperature.item() == 0.0 and one.temperature.item() == pytest.approx(MAX_LOGIT_SCALE)
    assert one.scale().item() == pytest.approx(100.0)


def test_uint8_frames_are_normalised_inside_the_policy_like_the_backbone_does():
    from nlgoals.frames import CLIP_MEAN, CLIP_STD, normalise

    torch.manual_seed(0)
    policy = CBCPolicy(PolicyConfig(spec_dim=3, hidden_dim=16))
    frames = torch.randint(0, 256, (2, 4, 3, 40, 40), dtype=torch.uint8)
    direct = (frames.float() / 255 - torch.tensor(CLIP_MEAN).view(3, 1, 1)) / torch.tensor(CLIP_STD).view(3, 1, 1)
    torch.testing.assert_close(normalise(frames), direct)
    # Channels-last memory (what the loader hands out) gives the same numbers.
    nhwc = frames.permute(0, 1, 3, 4, 2).contiguous().permute(0, 1, 4, 2, 3)
    torch.testing.assert_close(normalise(nhwc), direct)
    args = (torch.zeros(2, 4, 1), torch.randn(2, 3), torch.tensor([4, 2]))
    torch.testing.assert_close(policy(frames, *args), policy(direct, *args))
