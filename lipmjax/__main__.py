"""``python -m lipmjax``: the same as the ``lipmjax`` command."""

import sys

from lipmjax.cli import main

sys.exit(main())
