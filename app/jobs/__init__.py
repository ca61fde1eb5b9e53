"""The job service's core: the SQLite job store, the worker processes, and the metrics tailers."""
