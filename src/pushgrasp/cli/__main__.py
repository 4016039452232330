"""``python -m pushgrasp.cli ...``: the same as the ``pushgrasp`` command."""

import sys

from pushgrasp.cli import main

sys.exit(main())
