"""python -m orchestrator.cli: the quadcosim command."""

import sys

from . import main

sys.exit(main())
