"""The package's version: one place, read by ``crusher_pin.__version__``, the study run ids
and the packaging metadata (pyproject.toml, ``[tool.setuptools.dynamic]``)."""

__version__ = "0.1.0"
