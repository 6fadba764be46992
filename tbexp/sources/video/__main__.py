"""``python -m tbexp.sources.video {track,render} ...``."""

import sys

from .cli import main

sys.exit(main())
