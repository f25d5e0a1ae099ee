"""The ``rledctl`` command: a thin shell over the Python API (``rledctl.cli.main:main``).

:mod:`~rledctl.cli.main` holds the parser and the error handling, one module per
subcommand its ``configure(parser)`` and ``run(args)``, :mod:`~rledctl.cli.common` the
shared printing and argument types. Nothing outside this package imports it.
"""
