"""Run the ``smnac`` command as ``python -m smnac_ros.cli``."""

import sys

from smnac_ros.cli import main

sys.exit(main())
