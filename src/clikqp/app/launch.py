"""The `clikqp` command's entry point: start the command line, even if interrupted meanwhile.

Loading the command line imports Pinocchio and the QP solvers (about a second); a Ctrl-C in
that second ends in the command line's one error line and exit code 130, not a traceback.
"""

from __future__ import annotations

import sys


def main() -> int:
    """Return the exit code of `clikqp.app.cli.main` (130 if interrupted while it loads)."""
    try:
        from clikqp.app.cli import main as command_line
    except KeyboardInterrupt:
        print("clikqp: error: interrupted (SIGINT) while starting", file=sys.stderr)
        return 130
    return command_line()
