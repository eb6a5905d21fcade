"""``python -m sketchrig_nb.cli``: the ``sketchrig`` command."""
import sys

from . import main

sys.exit(main())
