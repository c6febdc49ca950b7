"""What a trained network gives out: activation files for gridstats (:func:`export_activations`, the layout of
``docs/activations.md``), path-integration accuracy (:func:`evaluate`), training curves, snapshots taken during
training, and the ``slgcm-export`` / ``slgcm-eval`` command-line tools."""

from typing import TYPE_CHECKING

from slgcm._lazy import attach

if TYPE_CHECKING:
    from slgcm.outputs.evaluate import EvalResult, evaluate
    from slgcm.outputs.export import export_activations, run_network
    from slgcm.outputs.snapshots import ActivationSnapshots
    from slgcm.outputs.writers import FORMATS, open_writer

# loaded on first use: the export and eval tools never import Lightning (slgcm._lazy)
__getattr__, __dir__ = attach(__name__, {
    "EvalResult": "slgcm.outputs.evaluate",
    "evaluate": "slgcm.outputs.evaluate",
    "export_activations": "slgcm.outputs.export",
    "run_network": "slgcm.outputs.export",
    "ActivationSnapshots": "slgcm.outputs.snapshots",
    "FORMATS": "slgcm.outputs.writers",
    "open_writer": "slgcm.outputs.writers",
})

__all__ = ["export_activations", "run_network", "evaluate", "EvalResult", "ActivationSnapshots", "open_writer",
           "FORMATS"]
