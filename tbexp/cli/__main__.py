"""``python -m tbexp.cli``: the ``tbexp`` command."""

import sys

from . import main

sys.exit(main())
