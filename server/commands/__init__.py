"""One module per `sfe` subcommand."""
