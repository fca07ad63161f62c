"""`python -m balance_opt` is `balance-opt`."""

import sys

from .cli import main

sys.exit(main())
