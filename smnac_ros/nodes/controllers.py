r"""
kinematic_controller and smnac_controller composed in one process, spun by one executor.

The same two nodes, with the same names, topics and parameters as when each runs alone
(``velocity_reference`` still goes over DDS between them, within one participant), for a
machine where two controller processes cost too much: one process, one interpreter, one
executor to wake up per message. Parameters come from a params file keyed by node name, so
both files of ``config/`` can be given at once::

    controllers --ros-args --params-file config/kinematic_controller.yaml \\
        --params-file config/smnac_controller.yaml

``smnac bench compute`` measures it (the ``composed`` chain) against the two processes.
"""

from __future__ import annotations

import sys

from smnac_ros.nodes.kinematic_controller import KinematicControllerNode
from smnac_ros.nodes.runner import run_nodes
from smnac_ros.nodes.smnac_controller import SmnacControllerNode

__all__ = ['main']


def main(args: list[str] | None = None) -> int:
    """Run both controllers until Ctrl-C; return 2 on an invalid parameter or state file."""
    return run_nodes('controllers', (KinematicControllerNode, SmnacControllerNode), args)


if __name__ == '__main__':
    sys.exit(main())
