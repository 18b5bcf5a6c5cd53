"""``python -m dualgraph``: see :mod:`dualgraph.app.cli`."""

import sys

from dualgraph.app.cli import main

sys.exit(main())
