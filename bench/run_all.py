"""Run every benchmark of smnac_ros and print its figures (same as ``smnac bench``)."""

import sys

from smnac_ros import bench

if __name__ == '__main__':
    sys.exit(bench.run(as_json='--json' in sys.argv[1:]))
