"""``python -m pcrl``: the same as the ``pcrl`` command."""

import sys

from pcrl.cli import main

sys.exit(main())
