"""The network: initial-state maps (Eqs. 3-4), the LSTM recurrence with its forget bias, shapes, options."""

import numpy as np
import pytest
import torch

from slgcm.errors import ConfigError
from slgcm.model.network import GridCellNet


def _np(t):
    return t.detach().numpy().astype(np.float64)


def _sig(x):
    return 1 / (1 + np.exp(-x))


@pytest.fixture
def net():
    torch.manual_seed(0)
    return GridCellNet(n_place=10, n_hd=4, hidden_size=6, bottleneck_size=5, dropout=0.5).eval()


def test_initial_state_is_separate_linear_maps_of_pc_and_hd(net):
    rng = np.random.default_rng(0)
    pc0, hd0 = rng.dirichlet(np.ones(10), size=3), rng.dirichlet(np.ones(4), size=3)
    h0, c0 = net.initial_state(torch.tensor(pc0, dtype=torch.float32), torch.tensor(hd0, dtype=torch.float32))
    want_h = pc0 @ _np(net.init_h_pc.weight).T + _np(net.init_h_pc.bias) + hd0 @ _np(net.init_h_hd.weight).T
    want_c = pc0 @ _np(net.init_c_pc.weight).T + _np(net.init_c_pc.bias) + hd0 @ _np(net.init_c_hd.weight).T
    np.testing.assert_allclose(_np(h0), want_h, atol=1e-5)
    np.testing.assert_allclose(_np(c0), want_c, atol=1e-5)
    # The four maps are distinct parameters (Eqs. 3 and 4 use separate weights).
    ws = [net.init_h_pc.weight, net.init_c_pc.weight]
    assert ws[0].data_ptr() != ws[1].data_ptr() and not torch.equal(ws[0], ws[1])


def test_forward_equals_numpy_lstm_from_the_initial_state(net):
    """An independent NumPy LSTM (Hochreiter & Schmidhuber gates, i f g o) run from (h0, c0) gives the outputs."""
    rng = np.random.default_rng(1)
    B, T = 2, 5
    x = rng.normal(size=(B, T, 3))
    pc0, hd0 = rng.dirichlet(np.ones(10), size=B), rng.dirichlet(np.ones(4), size=B)
    out = net(*(torch.tensor(a, dtype=torch.float32) for a in (x, pc0, hd0)))
    h = pc0 @ _np(net.init_h_pc.weight).T + _np(net.init_h_pc.bias) + hd0 @ _np(net.init_h_hd.weight).T
    c = pc0 @ _np(net.init_c_pc.weight).T + _np(net.init_c_pc.bias) + hd0 @ _np(net.init_c_hd.weight).T
    W, U = _np(net.lstm.weight_ih_l0), _np(net.lstm.weight_hh_l0)
    b = _np(net.lstm.bias_ih_l0) + _np(net.lstm.bias_hh_l0)
    H = 6
    hs = []
    for t in range(T):
        z = x[:, t] @ W.T + h @ U.T + b
        i, f, g, o = _sig(z[:, :H]), _sig(z[:, H : 2 * H]), np.tanh(z[:, 2 * H : 3 * H]), _sig(z[:, 3 * H :])
        c = f * c + i * g
        h = o * np.tanh(c)
        hs.append(h)
    hs = np.stack(hs, 1)
    np.testing.assert_allclose(_np(out.lstm), hs, atol=1e-5)
    bott = hs @ _np(net.bottleneck.weight).T
    np.testing.assert_allclose(_np(out.bottleneck), bott, atol=1e-5)
    np.testing.assert_allclose(_np(out.pc_logits), bott @ _np(net.pc_head.weight).T + _np(net.pc_head.bias),
                               atol=1e-5)
    np.testing.assert_allclose(_np(out.hd_logits), bott @ _np(net.hd_head.weight).T + _np(net.hd_head.bias),
                               atol=1e-5)
    assert out.pc_logits.shape == (B, T, 10) and out.hd_logits.shape == (B, T, 4)


def test_forget_bias_and_sonnet_init():
    torch.manual_seed(0)
    a = GridCellNet(8, 3, hidden_size=4, forget_bias=1.0, init="sonnet")
    bias = a.lstm.bias_ih_l0.detach()
    np.testing.assert_array_equal(bias[4:8].numpy(), 1.0)
    np.testing.assert_array_equal(np.delete(bias.numpy(), range(4, 8)), 0.0)
    assert torch.all(a.lstm.bias_hh_l0 == 0)
    std = 1 / np.sqrt(3 + 4)
    assert a.lstm.weight_hh_l0.abs().max() <= 2 * std + 1e-6
    torch.manual_seed(0)
    b = GridCellNet(8, 3, hidden_size=4, forget_bias=0.0)
    torch.manual_seed(0)
    c = GridCellNet(8, 3, hidden_size=4, forget_bias=1.0)
    np.testing.assert_allclose((c.lstm.bias_ih_l0 - b.lstm.bias_ih_l0).detach().numpy(), [0] * 4 + [1] * 4 + [0] * 8)


def test_bottleneck_bias_option_and_dropout_only_in_training():
    torch.manual_seed(0)
    assert GridCellNet(8, 3).bottleneck.bias is None
    net = GridCellNet(8, 3, bottleneck_bias=True, dropout=0.5)
    assert net.bottleneck.bias is not None
    args = (torch.randn(2, 4, 3), torch.softmax(torch.randn(2, 8), -1), torch.softmax(torch.randn(2, 3), -1))
    net.eval()
    assert torch.equal(net(*args).pc_logits, net(*args).pc_logits)
    net.train()
    assert not torch.equal(net(*args).pc_logits, net(*args).pc_logits)


def test_relu_bottleneck_is_the_rectified_linear_layer():
    torch.manual_seed(1)
    plain = GridCellNet(8, 3, hidden_size=6, bottleneck_size=5).eval()
    relu = GridCellNet(8, 3, hidden_size=6, bottleneck_size=5, bottleneck_activation="relu").eval()
    relu.load_state_dict(plain.state_dict())
    args = (torch.randn(2, 4, 3), torch.softmax(torch.randn(2, 8), -1), torch.softmax(torch.randn(2, 3), -1))
    a, b = plain(*args), relu(*args)
    assert (a.bottleneck < 0).any()  # so that the rectification is visible
    torch.testing.assert_close(b.bottleneck, a.bottleneck.clamp_min(0))
    torch.testing.assert_close(b.pc_logits, relu.pc_head(a.bottleneck.clamp_min(0)))


@pytest.mark.parametrize("kwargs", [dict(init="xavier"), dict(dropout=1.0), dict(bottleneck_activation="tanh")])
def test_bad_options(kwargs):
    with pytest.raises(ConfigError, match="expected"):
        GridCellNet(8, 3, **kwargs)


def test_bit_dropout_is_bernoulli_half_scaled_and_seeded():
    from slgcm.model.dropout import BitDropout

    x = torch.ones(64, 100, 256, requires_grad=True)
    d = BitDropout(0.5).train()
    torch.manual_seed(3)
    y = d(x)
    kept = (y != 0).float()
    assert set(torch.unique(y).tolist()) == {0.0, 2.0} and y.dtype == torch.float32
    yb = BitDropout(0.5).train()(torch.ones(8, 16, dtype=torch.bfloat16))  # the uint8 multiplier keeps x's dtype
    assert yb.dtype == torch.bfloat16 and set(torch.unique(yb.float()).tolist()) == {0.0, 2.0}
    assert abs(kept.mean().item() - 0.5) < 0.005  # 1.6M draws: the std of the mean is 0.0004
    # Neighbouring elements are independent (no bit pattern leaks through the unpacking).
    k = kept.view(-1)
    assert abs(torch.corrcoef(torch.stack([k[:-1], k[1:]]))[0, 1].item()) < 0.01
    y.sum().backward()
    assert torch.equal(x.grad, y.detach())  # the gradient uses the same mask and scale
    torch.manual_seed(3)
    assert torch.equal(BitDropout(0.5).train()(x), y)
    assert torch.equal(d.eval()(x), x)
    q = BitDropout(0.25).train()(torch.ones(100_000))
    assert abs((q == 0).float().mean().item() - 0.25) < 0.01 and q.max().item() == pytest.approx(4 / 3)
