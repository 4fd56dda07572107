"""One module per CLI command (see :mod:`gaitangles.cli`)."""
