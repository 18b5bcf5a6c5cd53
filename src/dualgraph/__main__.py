"""``python -m dualgraph``: see :mod:`dualgraph.cli`."""

import sys

from dualgraph.cli import main

sys.exit(main())
