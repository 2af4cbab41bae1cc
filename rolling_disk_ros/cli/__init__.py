"""The ``rolling-disk`` command line: one subcommand per module of this package."""
