"""`python -m tcidm_core.cli`: the `tcidm` command."""

import sys

from tcidm_core.cli import main

sys.exit(main())
