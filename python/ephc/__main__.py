"""``python -m ephc`` runs the ``ephc`` command line."""

import sys

from .cli import main

sys.exit(main())
