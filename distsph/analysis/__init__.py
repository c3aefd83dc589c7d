"""Wave analysis of the sampled free surface (SCHEME.md, "Wave analysis").

- :mod:`distsph.analysis.wave`: pure numpy theory and measurements (peak
  tracking, wave speed, sigma_II, still-water level, KdV shape fit).
- :mod:`distsph.analysis.synthetic`: exact KdV soliton records sampled the way
  the solver samples, for tests.
- :mod:`distsph.analysis.report`: reads ``RUN_DIR/run.h5`` and writes figures,
  JSON summaries and ``report.md`` (imports h5py and matplotlib on use).
"""
