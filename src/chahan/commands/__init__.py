"""One module per ``chahan`` subcommand; see chahan.cli."""
