"""The ``rledctl`` command: a thin shell over the Python API (``rledctl.cli.main:main``)."""
