"""Loss against a hand computation; TF1 RMSProp against a direct NumPy transcription of its update."""

import math

import numpy as np
import pytest
import torch

from slgcm.errors import ConfigError
from slgcm.model.loss import l2_penalty, readout_cross_entropy, soft_cross_entropy
from slgcm.model.network import GridCellNet
from slgcm.model.optim import TFRMSProp


def test_soft_cross_entropy_by_hand():
    z = torch.tensor([[0.0, math.log(2.0), math.log(3.0)], [1.0, 1.0, 1.0]])
    t = torch.tensor([[0.5, 0.5, 0.0], [0.2, 0.3, 0.5]])
    # Row 1: softmax = (1, 2, 3) / 6; CE = -(0.5 ln(1/6) + 0.5 ln(2/6)). Row 2: uniform, CE = ln 3.
    row1 = -(0.5 * math.log(1 / 6) + 0.5 * math.log(2 / 6))
    assert soft_cross_entropy(z, t).item() == pytest.approx((row1 + math.log(3)) / 2, rel=1e-6)


def test_soft_cross_entropy_gradient_is_softmax_minus_target():
    rng = np.random.default_rng(0)
    z = torch.tensor(rng.normal(size=(4, 3, 7)), requires_grad=True)
    t = torch.tensor(rng.dirichlet(np.ones(7), size=(4, 3)))
    soft_cross_entropy(z, t).backward()
    zn = z.detach().numpy()
    p = np.exp(zn) / np.exp(zn).sum(-1, keepdims=True)
    np.testing.assert_allclose(z.grad.numpy(), (p - t.numpy()) / 12, atol=1e-6)


def _two_heads(seed=0, R=(3, 5), D=6, K=(9, 4)):
    torch.manual_seed(seed)
    heads = [torch.nn.Linear(D, k) for k in K]
    rng = np.random.default_rng(seed)
    z = torch.tensor(rng.normal(size=(*R, D)), dtype=torch.float32, requires_grad=True)
    ts = [torch.tensor(rng.dirichlet(np.ones(k), size=R), dtype=torch.float32) for k in K]
    return z, heads, ts


def _grads(loss, z, heads):
    params = [z, *(p for h in heads for p in (h.weight, h.bias))]
    return torch.autograd.grad(loss, params)


def test_fused_readout_loss_equals_heads_then_soft_cross_entropy():
    z, heads, ts = _two_heads()
    fused = readout_cross_entropy(z, heads, ts)
    plain = [soft_cross_entropy(h(z), t) for h, t in zip(heads, ts, strict=True)]
    for a, b in zip(fused, plain, strict=True):
        assert a.item() == pytest.approx(b.item(), rel=1e-6)
    # weighted sum, so that each head's upstream gradient differs (2 and 0.5)
    for a, b in zip(_grads(2 * fused[0] + 0.5 * fused[1], z, heads), _grads(2 * plain[0] + 0.5 * plain[1], z, heads), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-7)


def test_fused_readout_loss_gradient_against_a_numpy_transcription():
    z, heads, ts = _two_heads(seed=1, R=(7,), D=3, K=(5, 2))
    loss = sum(readout_cross_entropy(z, heads, ts))
    dz = torch.autograd.grad(loss, z)[0].numpy()
    zn, want = z.detach().numpy().astype(np.float64), 0.0
    for h, t in zip(heads, ts, strict=True):
        a = zn @ h.weight.detach().numpy().T + h.bias.detach().numpy()
        p = np.exp(a - a.max(-1, keepdims=True))
        p /= p.sum(-1, keepdims=True)
        want = want + (p - t.numpy()) @ h.weight.detach().numpy() / 7
    np.testing.assert_allclose(dz, want, atol=1e-6)


def test_fused_readout_loss_under_bf16_autocast_is_close_to_float32():
    z, heads, ts = _two_heads(seed=2, R=(64,), D=32, K=(16, 8))
    with torch.autocast("cpu", dtype=torch.bfloat16):
        low = readout_cross_entropy(z.bfloat16(), heads, ts)
    high = readout_cross_entropy(z, heads, ts)
    for a, b in zip(low, high, strict=True):
        assert a.dtype == torch.float32 and a.item() == pytest.approx(b.item(), rel=2e-2)
    g_low = torch.autograd.grad(sum(low), heads[0].weight)[0]
    g_high = torch.autograd.grad(sum(high), heads[0].weight)[0]
    assert g_low.dtype == torch.float32
    assert float((g_low - g_high).norm() / g_high.norm()) < 0.05


def test_fused_readout_loss_gradients_one_loss_at_a_time():
    # per-loss gradients (retain_graph) must equal those of the plain path: nothing saved is modified in place
    z, heads, ts = _two_heads(seed=3)
    fused = readout_cross_entropy(z, heads, ts)
    plain = [soft_cross_entropy(h(z), t) for h, t in zip(heads, ts, strict=True)]
    for j in (0, 1, 0):
        got = torch.autograd.grad(fused[j], z, retain_graph=True)[0]
        want = torch.autograd.grad(plain[j], z, retain_graph=True)[0]
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-7)


def test_fused_readout_loss_gradient_dtypes_under_bf16():
    z, heads, ts = _two_heads(seed=4, R=(32,), D=8, K=(6, 3))
    zb = z.detach().bfloat16().requires_grad_(True)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        loss = sum(readout_cross_entropy(zb, heads, ts))
    loss.backward()
    assert zb.grad.dtype == torch.bfloat16
    assert all(p.grad.dtype == torch.float32 for h in heads for p in (h.weight, h.bias))


def test_fused_readout_loss_refuses_mismatched_heads():
    z, heads, ts = _two_heads()
    with pytest.raises(ConfigError, match="one target per head"):
        readout_cross_entropy(z, heads, ts[:1])


def test_l2_penalty_only_on_named_weights():
    torch.manual_seed(0)
    net = GridCellNet(5, 3, hidden_size=4, bottleneck_size=6)
    want = 1e-3 * 0.5 * sum(float((w.detach().double() ** 2).sum())
                            for w in (net.bottleneck.weight, net.pc_head.weight, net.hd_head.weight))
    assert l2_penalty(net, 1e-3).item() == pytest.approx(want, rel=1e-5)
    l2_penalty(net, 1e-3).backward()
    assert net.lstm.weight_ih_l0.grad is None and net.pc_head.bias.grad is None
    np.testing.assert_allclose(net.pc_head.weight.grad.numpy(), 1e-3 * net.pc_head.weight.detach().numpy(),
                               rtol=1e-5)
    with pytest.raises(ConfigError, match="unknown"):
        l2_penalty(net, 1e-3, ["bottleneck.bias"])


def _tf_rmsprop_numpy(w, grads, lr, rho, mu, eps):
    """TF 1.x training_ops ApplyRMSProp, transcribed: ms starts at 1, mom at 0."""
    ms, mom = np.ones_like(w), np.zeros_like(w)
    for g in grads:
        ms = rho * ms + (1 - rho) * g * g
        mom = mu * mom + lr * g / np.sqrt(ms + eps)
        w = w - mom
    return w


def test_tf_rmsprop_matches_numpy_transcription():
    rng = np.random.default_rng(0)
    w0 = rng.normal(size=(3, 4))
    grads = [rng.normal(scale=s, size=(3, 4)) for s in (1.0, 1e-3, 0.5, 1e-5, 2.0, 0.1)]
    p = torch.nn.Parameter(torch.tensor(w0))
    opt = TFRMSProp([p], lr=1e-2, decay=0.9, momentum=0.9, eps=1e-10)
    for g in grads:
        p.grad = torch.tensor(g)
        opt.step()
    want = _tf_rmsprop_numpy(w0, grads, 1e-2, 0.9, 0.9, 1e-10)
    np.testing.assert_allclose(p.detach().numpy(), want, rtol=1e-12, atol=1e-14)
    # torch's RMSprop (ms from 0, eps outside the sqrt) gives a different trajectory: the test can tell.
    q = torch.nn.Parameter(torch.tensor(w0))
    ref = torch.optim.RMSprop([q], lr=1e-2, alpha=0.9, momentum=0.9, eps=1e-10)
    for g in grads:
        q.grad = torch.tensor(g)
        ref.step()
    assert np.abs(q.detach().numpy() - want).max() > 1e-3


def test_tf_rmsprop_with_value_clipping_steps_like_scaled_sign():
    """Under clip 1e-5 and ms≈1 (warm-up), the first step is lr·clip(g)/sqrt(0.9 + 0.1 g²) per element."""
    w0 = np.zeros(4)
    g = np.array([1.0, -3.0, 5e-6, -2e-6])
    p = torch.nn.Parameter(torch.tensor(w0))
    p.grad = torch.tensor(g)
    torch.nn.utils.clip_grad_value_([p], 1e-5)
    TFRMSProp([p], lr=0.1).step()
    gc = np.clip(g, -1e-5, 1e-5)
    np.testing.assert_allclose(p.detach().numpy(), -0.1 * gc / np.sqrt(0.9 + 0.1 * gc**2 + 1e-10), rtol=1e-12)


def test_tf_rmsprop_bad_hyperparameters():
    with pytest.raises(ConfigError, match="expected lr > 0"):
        TFRMSProp([torch.nn.Parameter(torch.zeros(1))], lr=0.0)


def _tiny_parts():
    """8 place cells, 4 HD cells, a 6-unit LSTM with a 5-unit linear layer, and a batch of 2 × 3 steps."""
    from slgcm.model.cells import HeadDirectionCells, PlaceCells

    torch.manual_seed(0)
    place = PlaceCells(8, 0.3, [[-1, 1], [-1, 1]], seed=0)
    hd = HeadDirectionCells(4, 20.0, seed=0)
    net = GridCellNet(8, 4, hidden_size=6, bottleneck_size=5)
    batch = {"ego_vel": torch.randn(2, 3, 3), "init_pos": torch.rand(2, 2) - 0.5, "init_hd": torch.zeros(2),
             "target_pos": torch.rand(2, 3, 2) - 0.5, "target_hd": torch.rand(2, 3)}
    return net, place, hd, batch


def test_loss_weights_scale_each_term_by_hand():
    from slgcm.training.module import GridCellModule

    net, place, hd, batch = _tiny_parts()
    m = GridCellModule(net, place, hd, optimizer=None, weight_decay=1e-3, pc_loss_weight=2.0, hd_loss_weight=0.5)
    m.eval()
    terms = m.losses(batch, m.features(batch).readout_input)
    want = 2.0 * terms["loss_pc"] + 0.5 * terms["loss_hd"] + terms["l2"]
    assert terms["loss"].item() == pytest.approx(want.item(), rel=1e-6)
    assert terms["loss_pc"].item() == pytest.approx(
        soft_cross_entropy(m(batch).pc_logits, place.code(batch["target_pos"])).item(), rel=1e-6)
    with pytest.raises(ConfigError, match="pc_loss_weight"):
        GridCellModule(net, place, hd, optimizer=None, pc_loss_weight=-1.0)


def test_hd_loss_counts_from_its_start_step_only():
    from types import SimpleNamespace

    from slgcm.training.module import GridCellModule

    net, place, hd, batch = _tiny_parts()
    m = GridCellModule(net, place, hd, optimizer=None, hd_loss_weight=0.5, hd_loss_start_step=7)
    m.eval()
    for step, w_hd in ((0, 0.0), (6, 0.0), (7, 0.5), (100, 0.5)):
        m._trainer = SimpleNamespace(global_step=step)
        net.zero_grad()
        terms = m.losses(batch, m.features(batch).readout_input)
        assert terms["loss"].item() == pytest.approx((terms["loss_pc"] + w_hd * terms["loss_hd"]).item(), rel=1e-6)
        terms["loss"].backward()
        # the head-direction readout learns only once its term counts
        assert (net.hd_head.weight.grad.abs().max().item() > 0) == (w_hd > 0), step
    m._trainer = None
    for bad in (-1, 2.5, True):
        with pytest.raises(ConfigError, match="hd_loss_start_step"):
            GridCellModule(net, place, hd, optimizer=None, hd_loss_start_step=bad)


@pytest.mark.filterwarnings("ignore:You are trying to `self.log")  # no Trainer here, on purpose
def test_a_nan_loss_stops_training_with_a_clear_error():
    from slgcm.errors import TrainingError
    from slgcm.training.module import GridCellModule

    net, place, hd, batch = _tiny_parts()
    m = GridCellModule(net, place, hd, optimizer=None)
    assert torch.isfinite(m.training_step(batch, 0))  # a finite loss passes
    batch["ego_vel"][0, 1, 0] = float("nan")  # one bad input sample poisons the loss
    with pytest.raises(TrainingError, match="expected a finite loss, got nan"):
        m.training_step(batch, 0)


def test_a_deferred_loss_check_names_the_first_non_finite_step():
    """On an accelerator the finiteness of the loss is read on logged steps and before checkpoints only (no
    device sync per step); forced on here, the error still names the first bad step and its losses."""
    from types import SimpleNamespace

    from slgcm.errors import TrainingError
    from slgcm.training.module import GridCellModule

    net, place, hd, good = _tiny_parts()
    m = GridCellModule(net, place, hd, optimizer=None)
    m.defer_loss_check = True
    m._trainer = SimpleNamespace(global_step=0, log_every_n_steps=5)  # steps 4, 9, ... are logged
    bad = {k: v.clone() for k, v in good.items()}
    bad["ego_vel"][1, 2, 1] = float("nan")
    worse = {k: v.clone() for k, v in good.items()}
    worse["ego_vel"][:] = float("nan")
    for step, batch in enumerate([good, good, bad, worse]):  # steps 2 and 3 are bad: the first one is reported
        m._trainer.global_step = step
        m.training_step(batch, step)  # steps 0-3 are not logged, so nothing is read yet
    with pytest.raises(TrainingError, match="got nan at step 2 "):
        m.on_save_checkpoint({})  # no checkpoint of NaN weights
    m._trainer.global_step = 4
    with pytest.raises(TrainingError, match="got nan at step 2 "):
        m.training_step(good, 4)
    fresh = GridCellModule(m.net, place, m.hd, optimizer=None)
    fresh.defer_loss_check = True
    fresh._nonfinite.record(0, m.losses(good, m.features(good).readout_input))
    fresh._nonfinite.raise_if_seen()  # all finite: nothing to raise
