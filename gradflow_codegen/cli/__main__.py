"""``python -m gradflow_codegen.cli``: the command line."""

import sys

from . import main

sys.exit(main())
