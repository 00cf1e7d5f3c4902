"""One module per ``shipnav`` sub-command: ``add_parser(subparsers)`` and ``run(args) -> int``."""
