"""The ``pedsimkit`` command line (typer)."""
