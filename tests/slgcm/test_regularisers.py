"""Issue 15's network levers: recurrent and activity L2, a ReLU on the LSTM output, and the LSTM's cell state."""

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from slgcm.errors import ConfigError
from slgcm.model.loss import activity_penalty, recurrent_penalty
from slgcm.model.network import GridCellNet
from slgcm.outputs.export import export_activations
from slgcm.training.build import build_module

BIN = Path(sys.executable).parent
EXTENT = [[-1.0, 1.0], [-1.0, 1.0]]


def _net(**kw):
    torch.manual_seed(0)
    return GridCellNet(16, 4, hidden_size=8, bottleneck_size=6, dropout=0.0, **kw)


def test_recurrent_penalty_value_and_gradient():
    net = _net()
    w = net.lstm.weight_hh_l0
    with torch.no_grad():  # a hand-computable matrix: entries 0.01·k, k = 0 … 255
        w.copy_(torch.arange(w.numel(), dtype=torch.float32).reshape(w.shape) * 0.01)
    value = recurrent_penalty(net.lstm, 0.5)
    want = 0.5 * 0.5 * sum((0.01 * k) ** 2 for k in range(w.numel()))
    assert value.item() == pytest.approx(want, rel=1e-6)
    value.backward()
    torch.testing.assert_close(w.grad, 0.5 * w.detach())  # d/dW of λ·½‖W‖² is λW
    assert net.lstm.weight_ih_l0.grad is None  # only the hidden-to-hidden weights


def test_activity_penalty_value_and_gradient():
    z = torch.tensor([[[1.0, -2.0], [3.0, 0.0]]], requires_grad=True)  # (1, 2, 2)
    value = activity_penalty(z, 0.1)
    assert value.item() == pytest.approx(0.1 * (1 + 4 + 9 + 0) / 4)
    value.backward()
    torch.testing.assert_close(z.grad, 2 * 0.1 * z.detach() / 4)


def test_the_module_adds_the_terms_only_when_asked(compose_cfg, dataset_parquet):
    batch = {"init_pos": torch.zeros(3, 2), "init_hd": torch.zeros(3), "ego_vel": torch.rand(3, 5, 3),
             "target_pos": torch.rand(3, 5, 2) * 2 - 1, "target_hd": torch.rand(3, 5) * 6 - 3}
    base = compose_cfg("experiment=smoke", f"data.root={dataset_parquet}")
    plain = build_module(base, EXTENT).eval()  # eval: no dropout, so both modules see the same readout input
    f = plain.features(batch)
    terms = plain.losses(batch, f.readout_input, f.bottleneck)
    assert set(terms) == {"loss", "loss_pc", "loss_hd", "l2"}  # the default run's terms, unchanged
    on = compose_cfg("experiment=smoke", f"data.root={dataset_parquet}", "model.recurrent_l2=0.01",
                     "model.activity_l2=0.2")
    module = build_module(on, EXTENT).eval()
    module.net.load_state_dict(plain.net.state_dict())
    f = module.features(batch)
    with_terms = module.losses(batch, f.readout_input, f.bottleneck)
    want_rec = 0.01 * 0.5 * (module.net.lstm.weight_hh_l0 ** 2).sum()
    want_act = 0.2 * (f.bottleneck ** 2).mean()
    torch.testing.assert_close(with_terms["recurrent_l2"], want_rec)
    torch.testing.assert_close(with_terms["activity_l2"], want_act)
    torch.testing.assert_close(with_terms["loss"], terms["loss"] + want_rec + want_act)
    with pytest.raises(ConfigError, match="activity_l2"):
        module.losses(batch, f.readout_input)


@pytest.mark.parametrize("override", ["model.recurrent_l2=-1", "model.activity_l2=nan"])
def test_a_negative_or_non_finite_coefficient_is_refused(compose_cfg, dataset_parquet, override):
    # Hydra wraps the ConfigError of the constructor; slgcm-train prints its message as one line (exit 2)
    name = override.split("=")[0].split(".")[1]
    with pytest.raises(Exception, match=rf"expected model\.{name} to be a finite number >= 0"):
        build_module(compose_cfg("experiment=smoke", f"data.root={dataset_parquet}", override), EXTENT)


def test_relu_on_the_lstm_output_feeds_the_linear_layer_a_non_negative_input():
    plain, relu = _net(), _net(lstm_activation="relu")
    relu.load_state_dict(plain.state_dict())
    v, p, h = torch.randn(2, 6, 3), torch.rand(2, 16), torch.rand(2, 4)
    a, b = plain.features(v, p, h), relu.features(v, p, h)
    torch.testing.assert_close(a.lstm, b.lstm)  # the exported h_t is the raw one either way
    assert (a.lstm < 0).any()
    torch.testing.assert_close(b.bottleneck, relu.bottleneck(torch.relu(a.lstm)))
    with pytest.raises(ConfigError, match="lstm_activation"):
        _net(lstm_activation="tanh")


def test_cell_states_agree_with_the_fused_lstm():
    """An independent check: the last step of the unrolled c_t is torch.nn.LSTM's own c_n, and h_t = o·tanh(c_t)
    rebuilt from it matches the fused LSTM's hidden states at every step."""
    net = _net().eval()
    v, p, h = torch.randn(3, 7, 3), torch.rand(3, 16), torch.rand(3, 4)
    c = net.cell_states(v, p, h)
    h0, c0 = net.initial_state(p, h)
    hs, (_, c_n) = net.lstm(v, (h0[None], c0[None]))
    assert c.shape == (3, 7, 8)
    torch.testing.assert_close(c[:, -1], c_n[0], atol=1e-6, rtol=1e-5)
    # one step of the fused LSTM from (h_{t-1}, c_{t-1}) gives c_t
    for t in (1, 4, 6):
        _, (_, c_t) = net.lstm(v[:, t : t + 1], (hs[:, t - 1][None], c[:, t - 1][None]))
        torch.testing.assert_close(c[:, t], c_t[0], atol=1e-6, rtol=1e-5)


def test_export_with_the_lstm_cell_state(trained, dataset_parquet, tmp_path):
    out = export_activations(trained, dataset_parquet, tmp_path / "a.h5", lstm_cell=True)
    plain = export_activations(trained, dataset_parquet, tmp_path / "b.h5")
    with h5py.File(out) as f, h5py.File(plain) as g:
        assert f["lstm_cell"].shape == f["lstm"].shape == (16, 20, 16)
        assert "lstm_cell" not in g
        np.testing.assert_array_equal(f["activations"][()], g["activations"][()])
        # |h_t| = |o_t · tanh(c_t)| <= |tanh(c_t)|: the hidden state never exceeds the cell state's tanh
        assert np.all(np.abs(f["lstm"][()]) <= np.abs(np.tanh(f["lstm_cell"][()])) + 1e-6)
    p = subprocess.run([str(BIN / "slgcm-export"), str(trained), "--data", str(dataset_parquet), "--out",
                        str(tmp_path / "c.npz"), "--lstm-cell"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    with np.load(tmp_path / "c.npz") as z:
        assert z["lstm_cell"].shape == (16, 20, 16)
