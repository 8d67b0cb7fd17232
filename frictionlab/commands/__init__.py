"""CLI subcommands: each module offers ``add_parser(subparsers)`` and ``run(args)``."""
