"""The thesis's studies as data and reports (``twin study``).

- :mod:`twin.studies.spec` — study files (``models/studies/*.toml``);
- :mod:`twin.studies.points` — one point: settings resolved, the solver run, its row;
- :mod:`twin.studies.metrics` — scalar metrics of a point from the solver's outputs;
- :mod:`twin.studies.report` — verdicts, sensitivity rows, ``report.md``, thesis figure conventions;
- :mod:`twin.studies.registry` — study name -> its module (extra metrics, figures, published values);
- :mod:`twin.studies.validation_doc` — ``validation.md`` over all studies.
"""
