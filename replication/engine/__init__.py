"""The engine: generic stage machinery that knows no study: the declared stage and its evaluation with exact keys
(``pipeline``), the pickle-free cache and codec, the configuration views stages compute on, the executors (this
process, a local pool, Dask), signals, the output writer, tables as data and study folders."""
