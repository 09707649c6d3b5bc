"""python -m orchestrator: the quadcosim command."""

import sys

from .cli import main

sys.exit(main())
