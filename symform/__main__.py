"""``python -m symform``: the same command as the ``symform`` console script."""

import sys

from symform.cli import main

if __name__ == "__main__":  # pragma: no branch
    sys.exit(main())
