"""The ``teamloc`` command (also ``python -m teamloc``): :func:`teamloc.cli.main`.

Loading the command line's modules (numpy, numba, MuJoCo) takes a couple of seconds; a Ctrl-C
then is reported like one during a command - ``interrupted``, exit code 130 - without a
traceback.
"""

from __future__ import annotations

import sys


def main() -> int:
    """Run the ``teamloc`` command line (see :mod:`teamloc.cli`); returns the exit code."""
    try:
        from teamloc.cli import main as run
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return run()


if __name__ == "__main__":
    sys.exit(main())
