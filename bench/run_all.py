"""Run the benchmarks of smnac_ros and print their figures (smnac bench cost, tracking)."""

import sys

from smnac_ros.cli import main

if __name__ == '__main__':
    code = main(['bench', 'cost', *sys.argv[1:2]])
    sys.exit(code or main(['bench', 'tracking', '--output', 'bench/results/tracking.md']))
