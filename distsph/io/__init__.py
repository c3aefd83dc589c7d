"""Output and restart files of a run: the writers own every MPI call of the I/O.

- ``vtk.py``: ``VTKSeriesWriter``, one compressed ``.vtu`` piece per rank and output
  time, a hand-written ``.pvtu`` master per time and the ``run.pvd`` collection.
- ``hdf5.py``: ``HDF5RunWriter``, the one logical ``run.h5`` (snapshots, sampled
  surface, gauges, metadata), per-rank files joined by virtual datasets or one
  MPI-IO file.
- ``checkpoint.py``: ``write_checkpoint``, ``latest_checkpoint``, ``read_checkpoint``:
  plain-HDF5 restart data, written aside and renamed into place.
- ``render.py``: ``render_png``, a picture of one snapshot coloured by speed.
- ``layout.py``: ``run_dir_problem``, whether a folder is a run directory that ``analyze`` or
  ``render`` can read; ``run_meta`` and ``output_settings``, a run's ``/meta`` and output keys;
  ``folder_problem`` and ``make_folder``, an ``--out`` folder checked and made.
- ``_collective.py``: ``run_on_all``, a failure on one rank raised on every rank (no writer hangs).

The file layout is ``docs/run_layout.md``. Every writer takes an mpi4py
communicator (size 1 is fine) and never imports mpi4py at module import time; a rank
that owns no particle takes part in every call with empty arrays.
"""
