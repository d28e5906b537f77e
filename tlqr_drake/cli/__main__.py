"""``python -m tlqr_drake.cli``: the same as the ``tlqr-drake`` command."""

import sys

from tlqr_drake.cli import main

if __name__ == "__main__":
    sys.exit(main())
