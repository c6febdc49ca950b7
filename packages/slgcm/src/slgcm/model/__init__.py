"""The network and what it is trained against: the LSTM (:class:`GridCellNet`), the place- and head-direction-cell
ensembles that give its targets, the losses and the TensorFlow-faithful RMSProp.

Plain ``torch.nn`` code: nothing here knows about Lightning, datasets or files.
"""

from slgcm.model.cells import TARGET_TYPES, HeadDirectionCells, PlaceCells
from slgcm.model.dropout import BitDropout
from slgcm.model.loss import DEFAULT_DECAYED, l2_penalty, readout_cross_entropy, soft_cross_entropy
from slgcm.model.network import INIT_SCHEMES, Features, GridCellNet, NetOutput
from slgcm.model.optim import TFRMSProp
from slgcm.model.softmax import log_softmax, softmax

__all__ = ["GridCellNet", "NetOutput", "Features", "INIT_SCHEMES", "PlaceCells", "HeadDirectionCells",
           "TARGET_TYPES", "BitDropout", "soft_cross_entropy", "readout_cross_entropy", "l2_penalty",
           "DEFAULT_DECAYED", "TFRMSProp", "softmax", "log_softmax"]
