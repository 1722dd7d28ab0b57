"""``python -m iiobs.cli``: the ``iiobs`` command."""

import sys

from . import main

sys.exit(main())
