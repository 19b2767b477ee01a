"""Sub-commands of the ``skyplume`` console script (see skyplume.cli)."""
