"""Wave analysis of the sampled free surface (SCHEME.md, "Wave analysis").

- :mod:`distsph.analysis.wave`: pure numpy theory and measurements (wave
  speed, sigma_II, still-water level, KdV shape fit, gauges), on the crest
  track of :mod:`distsph.analysis.peak`.
- :mod:`distsph.analysis.synthetic`: exact KdV soliton records sampled the way
  the solver samples, for tests.
- :mod:`distsph.analysis.record`: reads ``RUN_DIR/run.h5`` and its config
  (imports h5py on use); :mod:`distsph.analysis.report` measures each run and
  writes the JSON summaries and ``report.md``, with :mod:`distsph.analysis.messages`
  saying why a run has few or no speeds; :mod:`distsph.analysis.summaries` reads
  earlier summaries back and re-measures them; :mod:`distsph.analysis.fields`
  builds the summary fields and checks both share;
  :mod:`distsph.analysis.figures` draws its figures (matplotlib, on use) and
  :mod:`distsph.analysis.markdown` the Markdown report from the summaries.
- :mod:`distsph.analysis.acceptance`: the study's three checks, per resolution series.
- :mod:`distsph.analysis.sgn`: the Serre-Green-Naghdi equations (numpy), and
  :mod:`distsph.analysis.reference`, which writes their dam break of a case
  as a run directory (``distsph reference``); :mod:`distsph.analysis.settling`
  sets a run's speeds beside its SGN reference (the scheme's own error).
- :mod:`distsph.analysis.euler_soliton`: the exact Euler solitary wave's speed.
"""
