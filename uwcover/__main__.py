"""``python -m uwcover``: the same as the ``uwcover`` command."""
import sys

from uwcover.cli import main

sys.exit(main())
