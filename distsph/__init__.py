"""distsph: distributed weakly-compressible delta-SPH for free-surface water waves.

The package never initialises MPI on import: the communicator is made by
``distsph.decomp.distributor`` when a run starts. Physics and numerics modules
(``kernel``, ``continuity``, ``momentum``, ``diffusion``, ``walls``, ``eos``,
``integrator``, ``timestep``, ``neighbors``) hold pure Warp code without MPI;
``decomp/``, ``halo/`` and ``io/`` own every MPI call.
"""

__version__ = "0.1.0"
