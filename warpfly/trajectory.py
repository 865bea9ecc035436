"""Trajectories: a swarm's state per frame, streamed to disk as the run goes (Zarr or NumPy .npz), and read back.

Every array is named with its unit (``pos_cm``, ``vel_cm_s``, ``flap_deg``); enums are small integers whose
names are in the attributes (``enums``); the attributes also hold the scene (TOML text), seed, time step, frame
rate, versions and device, and static arrays hold the species of each butterfly and the flowers. Both formats
carry the same names: a Zarr group's attributes are the ``.npz``'s ``attrs.*`` entries (nested keys joined
with dots), and :func:`open_trajectory` reads either into the same :class:`Trajectory`.

Writing streams: ``.zarr`` keeps one chunk of frames per array in memory (chunks of whole frames, compressed
with Blosc/zstd), ``.npz`` appends each frame to one raw ``.npy`` file per array and zips them at the end, so
memory does not grow with the number of frames. The output appears under its name only when complete (before
that it lives under a hidden temporary name beside it, which a checkpoint can point to for resuming).

This module is the import path; the code is in three: ``trajectory_fields`` (what a trajectory holds),
``trajectory_writer`` and ``trajectory_reader``.
"""

from .trajectory_fields import ANGLES, BEHAVIOUR_FIELDS, CHUNK_BYTES, FRAME_FIELDS, flower_arrays, frame_values, versions
from .trajectory_reader import Trajectory, open_trajectory
from .trajectory_writer import TrajectoryWriter, check_path

__all__ = ["ANGLES", "BEHAVIOUR_FIELDS", "CHUNK_BYTES", "FRAME_FIELDS", "Trajectory", "TrajectoryWriter", "check_path",
           "flower_arrays", "frame_values", "open_trajectory", "versions"]
