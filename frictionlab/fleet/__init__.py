"""Fleet batch: one estimate per log over many logs, on a Dask cluster (``frictionlab batch``)."""
