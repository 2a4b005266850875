"""``python -m bat_opt.cli``: the ``bat-opt`` command line."""

import sys

from bat_opt.cli import main

sys.exit(main())
