"""``python -m hydrolog``: the ``hydrolog`` command (:func:`hydrolog.cli.main.main`)."""

import sys

from hydrolog.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
