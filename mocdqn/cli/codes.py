"""Exit statuses of the ``mocdqn`` command."""
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
