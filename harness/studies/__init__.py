"""Parameter studies: study files (:mod:`.study`), the executor of every batch of runs
(``paper``, ``study``, ``tune``; in-process or on dask, :mod:`.execute`), the Parquet
store keyed by run id and FMU build (:mod:`.store`), gain tuning (:mod:`.tune`), the
study figures (:mod:`.figures`) and the ``study``/``tune`` subcommands (:mod:`.cli`)."""
