"""
The sliding mode neuro-adaptive controller (SMNAC) of Rossomando, Soria and Carelli (2013).

A package by job: :mod:`.config` (the gains and limits, the network's layout),
:mod:`.records` (the gains and state records, each laid out from one table), :mod:`.laws`
(every equation, once), :mod:`.backend` (the laws compiled by numba or run by Python) and
:mod:`.controller` (the :class:`Smnac` object a node or the offline loop holds: input checks,
the state, the transaction).
"""

from smnac_ros.core.smnac.backend import BACKENDS, default_backend
from smnac_ros.core.smnac.config import (
    ADAPTATION_LAWS, CENTRE_LAYOUTS, default_centres, grid_centres, SmnacConfig)
from smnac_ros.core.smnac.controller import (
    Learned, PLAUSIBLE_FACTOR, Smnac, SmnacOutput, STATE_FORMAT)

__all__ = ['SmnacConfig', 'SmnacOutput', 'Smnac', 'Learned', 'default_centres',
           'grid_centres', 'STATE_FORMAT', 'ADAPTATION_LAWS', 'CENTRE_LAYOUTS',
           'PLAUSIBLE_FACTOR', 'BACKENDS', 'default_backend']
