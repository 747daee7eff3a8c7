"""Batch studies (sweeps): the spec (:mod:`.spec`, shipped specs in ``sweeps/``), the engine
that runs it (:mod:`.engine`) on a local pool (:mod:`.runner`) or a Dask cluster
(:mod:`.cluster`), and its rows, files and figures (:mod:`.metrics`, :mod:`.files`, :mod:`.plots`)."""
