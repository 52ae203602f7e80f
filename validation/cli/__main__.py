"""``python -m gyroval.validation.cli``."""

import sys

from gyroval.validation.cli.main import main

sys.exit(main())
