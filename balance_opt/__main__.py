"""`python -m balance_opt` is `balance-opt`."""

import sys

from balance_opt.cli.main import main

sys.exit(main())
