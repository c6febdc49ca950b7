"""Fixtures for the whole suite."""

import sys

import pytest


@pytest.fixture(autouse=True)
def _subnormals_back_on():
    """slgcm's ``train()`` flushes subnormals to zero for the rest of its process (slgcm.training.runtime), which is
    what a training process wants; in a pytest worker it leaked into later tests (hypothesis refuses to draw floats
    once subnormals are flushed). Turned back off after every test that loaded torch."""
    yield
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_flush_denormal(False)
