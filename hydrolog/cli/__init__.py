"""Click commands: the only package that imports click.  One module per command group."""
