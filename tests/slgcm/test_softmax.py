"""slgcm.model.softmax: the short-axis softmax and log-softmax equal torch's."""

import math

import pytest
import torch

from slgcm.model.softmax import SHORT_AXIS, log_softmax, softmax


def test_hand_computable_values():
    x = torch.tensor([[0.0, math.log(3.0)], [5.0, 5.0]])
    assert torch.allclose(softmax(x), torch.tensor([[0.25, 0.75], [0.5, 0.5]]), atol=1e-7)
    assert torch.allclose(log_softmax(x), torch.log(torch.tensor([[0.25, 0.75], [0.5, 0.5]])), atol=1e-6)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("shape", [(25_600, 12), (3, 7, 1), (4, 5, SHORT_AXIS - 1)])
def test_agrees_with_torch_on_short_axes(dtype, shape):
    g = torch.Generator().manual_seed(0)
    x = (torch.randn(shape, generator=g, dtype=torch.float64) * 30).to(dtype)  # exponents far beyond exp's range
    x.view(-1, shape[-1])[0, 0] = 1e4
    tol = {"rtol": 1e-6, "atol": 1e-7} if dtype == torch.float32 else {"rtol": 1e-12, "atol": 1e-14}
    p = softmax(x)
    assert p.dtype == dtype and p.shape == x.shape
    assert torch.allclose(p, torch.softmax(x, -1), **tol)
    assert torch.allclose(p.sum(-1), torch.ones(shape[:-1], dtype=dtype), **tol)
    assert torch.allclose(log_softmax(x), torch.log_softmax(x, -1), rtol=tol["rtol"], atol=10 * tol["atol"])


def test_minus_infinity_entries_get_zero_probability():
    x = torch.tensor([[0.0, -math.inf, 0.0]])
    assert torch.equal(softmax(x), torch.tensor([[0.5, 0.0, 0.5]]))
    assert torch.equal(log_softmax(x), torch.log_softmax(x, -1))


def test_undefined_rows_are_nan_as_in_torch():
    x = torch.tensor([[-math.inf, -math.inf], [math.nan, 0.0], [0.0, 1.0]])
    for ours, theirs in ((softmax, torch.softmax), (log_softmax, torch.log_softmax)):
        got, want = ours(x), theirs(x, -1)
        assert torch.isnan(got[:2]).all() and torch.isnan(want[:2]).all()
        assert torch.allclose(got[2], want[2], atol=1e-7)


def test_non_contiguous_empty_and_zero_dimensional_inputs():
    x = torch.randn(12, 50).T  # (50, 12), not contiguous
    assert not x.is_contiguous()
    assert torch.allclose(softmax(x), torch.softmax(x, -1), atol=1e-7)
    assert softmax(torch.empty(0, 12)).shape == (0, 12)
    assert torch.equal(softmax(torch.tensor(3.0)), torch.softmax(torch.tensor(3.0), -1))


def test_wide_axes_and_inputs_needing_a_gradient_go_to_torch():
    x = torch.randn(64, 256)
    assert torch.equal(softmax(x), torch.softmax(x, -1))
    y = torch.randn(64, 12, requires_grad=True)
    p = softmax(y)
    assert p.grad_fn is not None and torch.equal(p, torch.softmax(y, -1))
    (log_softmax(y)[:, 0].sum()).backward()
    assert y.grad is not None and torch.isfinite(y.grad).all()
