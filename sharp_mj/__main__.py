"""``python -m sharp_mj``: the ``sharp`` command."""

import sys

from sharp_mj.cli.main import main

sys.exit(main())
