"""``python -m sharp_mj.cli``: the ``sharp`` command."""

import sys

from sharp_mj.cli.main import main

sys.exit(main())
