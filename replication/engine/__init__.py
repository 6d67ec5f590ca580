"""The engine that runs the experiments: the declared stage graph, its evaluation with exact keys and a pickle-free
cache, the executors (this process, a local pool, Dask), the configuration views stages compute on, and seeding."""
