"""VDFP Lab's web side: the job service (FastAPI) and the 3D view. Depends on ``vdfp``, never the reverse."""

__version__ = "0.1.0"
