"""``python -m deepcov.cli``: the ``deepcov`` command."""

import sys

from deepcov.cli import main

sys.exit(main())
