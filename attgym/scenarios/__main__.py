"""``python -m attgym.scenarios``: rebuild (or ``--check``) the stored suite files."""

import sys

from attgym.scenarios.store import main

sys.exit(main())
