"""`python -m hil_sim` = `edarm-sim`."""

import sys

from .cli import main

sys.exit(main())
