"""One module per ``deepcov`` subcommand (see ``deepcov.cli``)."""
