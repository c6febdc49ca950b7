"""``trajgen import``: real trajectories (ROS bags, TUM, KITTI, CSV and .npz pose logs) into the dataset format.

One module per job: :mod:`~trajgen.importing.text` and :mod:`~trajgen.importing.rosbag` read logs,
:mod:`~trajgen.importing.resample` resamples them to dt, :mod:`~trajgen.importing.windows` cuts blocks and
windows and splits them, :mod:`~trajgen.importing.fields` computes the fields, :mod:`~trajgen.importing.writer`
and :mod:`~trajgen.importing.card` write the dataset; :mod:`~trajgen.importing.run` ties them together.
"""

from trajgen.importing.options import ImportOptions
from trajgen.importing.run import import_log

__all__ = ["ImportOptions", "import_log"]
