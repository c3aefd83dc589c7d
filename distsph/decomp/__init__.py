"""Slab decomposition along x: pure geometry (``layout``), cut placement
(``balance``) and the communicator (``distributor``, the only MPI user here).
"""
