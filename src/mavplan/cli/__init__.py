"""The `mavplan` command: argument parsing, progress display and exit codes only.

Each subcommand lives in its own module exposing `register(subparsers)`, which adds a
parser whose `func(args) -> int` default does the work by calling library functions.
"""
