"""``python -m taec.recording``: see :mod:`taec.recording.cli`."""

import sys

from taec.recording.cli import main

sys.exit(main())
