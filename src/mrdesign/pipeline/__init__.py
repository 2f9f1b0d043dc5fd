"""The design pipeline: a declared run of the whole chain with cached stages, the run report, parameter
sweeps and design optimisation on dask.distributed."""
