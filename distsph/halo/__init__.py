"""Ghost particles: periodic images (``periodic``), the x-halo between slabs and
migration (``exchange``, the only MPI user here), and the device-side
selection and packing they share (``pack``).
"""
