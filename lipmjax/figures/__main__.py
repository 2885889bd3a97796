"""``python -m lipmjax.figures OUTDIR [--quick]``: the same as ``lipmjax figures``."""

import sys

from lipmjax.figures import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1], quick="--quick" in sys.argv[2:]))
