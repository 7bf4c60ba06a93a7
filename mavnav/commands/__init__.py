"""One module per CLI subcommand; :mod:`mavnav.cli` imports them only when they run."""
