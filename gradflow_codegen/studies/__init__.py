"""Studies: ``sweep`` (grids of settings times initial states, in chunks, on threads or
Dask) and ``maps`` (seeded random obstacle maps and their models)."""
