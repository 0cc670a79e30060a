"""The ``tacdata`` command line: a thin typer layer over the library API."""
