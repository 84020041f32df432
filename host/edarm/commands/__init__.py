"""CLI sub-command modules. Each module defines `register(subparsers)`, which adds its
sub-commands; a sub-command's handler is `func(args) -> int` (the exit code)."""
