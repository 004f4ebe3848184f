"""`python -m crossrender`: the command line."""

import sys

from crossrender.cli import main

sys.exit(main())
