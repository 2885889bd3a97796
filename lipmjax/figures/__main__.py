"""``python -m lipmjax.figures OUTDIR [--quick] [--only NAME,...]``: ``lipmjax figures``."""

import sys

from lipmjax.app.cli import main

if __name__ == "__main__":
    sys.exit(main(["figures", *sys.argv[1:]]))
