"""Which training precision this machine can run: bf16 on the CPU needs oneDNN's bf16 LSTM kernels.

``trainer.precision=bf16-mixed`` (and ``trainer=ddp_cpu``, which asks for it) runs the LSTM through oneDNN, which
has bf16 LSTM kernels only on CPUs with AVX512-BF16 or AMX. Elsewhere (an AMD EPYC with AVX2, most laptops)
oneDNN raises "could not create a primitive descriptor for the LSTM forward propagation primitive" at the first
step. Rather than fail there, ``slgcm-train`` asks once, with a tiny probe, and **falls back to ``32-true`` with
one warning line** (the run's stored config then says ``32-true`` and records the request in
``precision_fallback``). The probe is the real operation (an LSTM forward and backward under CPU autocast), not a
reading of CPU flags, so it also follows oneDNN's own dispatch (emulated bf16 on plain AVX512, for instance).
"""

from __future__ import annotations

import functools

__all__ = ["BF16_PRECISIONS", "cpu_bf16_lstm_supported", "runs_on_cpu", "resolve_precision"]

#: Lightning precision values that run the LSTM under bf16 autocast ("bf16" is Lightning's alias of bf16-mixed).
#: ``bf16-true`` casts the weights instead, which oneDNN runs on AVX2 too, so it is left alone.
BF16_PRECISIONS = ("bf16-mixed", "bf16")


@functools.cache
def cpu_bf16_lstm_supported() -> bool:
    """Whether an ``nn.LSTM`` forward and backward pass under bf16 autocast works on this CPU (probed once).

    Takes about 40 ms the first time; the answer is cached for the process.
    """
    import torch

    lstm = torch.nn.LSTM(3, 4, batch_first=True)
    x = torch.zeros(2, 3, 3)
    try:
        with torch.autocast("cpu", dtype=torch.bfloat16):
            y, _ = lstm(x)
        y.float().sum().backward()
    except RuntimeError:
        return False
    return True


def runs_on_cpu(accelerator) -> bool:
    """Whether Lightning's ``accelerator`` setting trains on the CPU here (``auto`` without a GPU included).

    ``accelerator`` is a name or a Lightning ``Accelerator`` instance. ``auto`` on a machine without CUDA or MPS
    counts as the CPU (TPU and HPU hosts, which Lightning would also pick, are not told apart here).
    """
    if not isinstance(accelerator, str | None):
        from lightning.pytorch.accelerators import CPUAccelerator

        return isinstance(accelerator, CPUAccelerator)
    name = str(accelerator or "auto").lower()
    if name == "cpu":
        return True
    if name != "auto":
        return False
    import torch

    mps = getattr(torch.backends, "mps", None)
    return not torch.cuda.is_available() and not (mps is not None and mps.is_available())


def resolve_precision(precision, accelerator) -> tuple[object, str | None]:
    """The precision to train with, and a one-line warning when it differs from the one asked for.

    Parameters
    ----------
    precision : str or int
        Lightning's ``trainer.precision`` (``32-true``, ``bf16-mixed``, ``16-mixed``, ...).
    accelerator : str
        Lightning's ``trainer.accelerator``.

    Returns
    -------
    (precision, warning)
        ``precision`` unchanged, and ``None``, unless it is a bf16 precision on a CPU without bf16 LSTM kernels:
        then ``"32-true"`` and the warning to print.
    """
    if str(precision) not in BF16_PRECISIONS or not runs_on_cpu(accelerator) or cpu_bf16_lstm_supported():
        return precision, None
    return "32-true", (f"trainer.precision={precision} needs bf16 LSTM kernels (AVX512-BF16 or AMX), which this CPU "
                       "lacks; training in 32-true instead (set trainer.precision=32-true to silence this)")
