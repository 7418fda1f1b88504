"""The tooling around the method (ours): measuring it, tuning it, running it in bulk.

- :mod:`~facegen.tools.evaluate` -- feature-point error against reference points (NME);
- :mod:`~facegen.tools.tune` -- one threshold swept over a set of faces;
- :mod:`~facegen.tools.synthetic` -- synthetic faces with exact ground-truth points;
- :mod:`~facegen.tools.batch` -- thousands of photos, locally or on a Dask cluster.
"""
