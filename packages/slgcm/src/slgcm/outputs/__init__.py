"""What a trained network gives out: activation files for gridstats (:func:`export_activations`, the layout of
``docs/activations.md``), path-integration accuracy (:func:`evaluate`), training curves, snapshots taken during
training, and the ``slgcm-export`` / ``slgcm-eval`` command-line tools."""

from slgcm.outputs.evaluate import EvalResult, evaluate
from slgcm.outputs.export import export_activations, run_network
from slgcm.outputs.snapshots import ActivationSnapshots
from slgcm.outputs.writers import FORMATS, open_writer

__all__ = ["export_activations", "run_network", "evaluate", "EvalResult", "ActivationSnapshots", "open_writer",
           "FORMATS"]
