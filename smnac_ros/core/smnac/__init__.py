"""
The sliding mode neuro-adaptive controller (SMNAC) of Rossomando, Soria and Carelli (2013).

A package by job: :mod:`.config` (the gains and limits, the network's layout) and
:mod:`.controller` (the :class:`Smnac` object a node or the offline loop holds).
"""

from smnac_ros.core.smnac.config import (
    ADAPTATION_LAWS, CENTRE_LAYOUTS, default_centres, grid_centres, SmnacConfig)
from smnac_ros.core.smnac.controller import (
    jit_enabled, JIT_PROBLEM, jit_problem, PLAUSIBLE_FACTOR, Smnac, SmnacOutput, STATE_FORMAT)

__all__ = ['SmnacConfig', 'SmnacOutput', 'Smnac', 'default_centres', 'grid_centres',
           'STATE_FORMAT', 'ADAPTATION_LAWS', 'CENTRE_LAYOUTS', 'PLAUSIBLE_FACTOR',
           'jit_enabled', 'jit_problem', 'JIT_PROBLEM']
