"""
The sliding mode neuro-adaptive controller (SMNAC) of Rossomando, Soria and Carelli (2013).

A package by job: :mod:`.config` (the gains and limits, the network's layout, each setting's
metadata), :mod:`.records` (the gains and state records, each laid out from one table),
:mod:`.laws` (every equation, once), :mod:`.backend` (the laws compiled by numba or run by
Python), :mod:`.controller` (the :class:`Smnac` object a node or the offline loop holds: input
checks, the state, the transaction) and :mod:`.reconfigure` (what a change of settings keeps).

The names below are loaded when first used (PEP 562), so that importing one module of the
package (``laws``, which :mod:`smnac_ros.core.filters` uses) loads no other.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__all__ = ['SmnacConfig', 'SmnacOutput', 'Smnac', 'Learned', 'default_centres',
           'grid_centres', 'STATE_FORMAT', 'ADAPTATION_LAWS', 'CENTRE_LAYOUTS',
           'PLAUSIBLE_FACTOR', 'BACKENDS', 'default_backend']

#: where each public name lives
_HOME = {'SmnacConfig': 'config', 'default_centres': 'config', 'grid_centres': 'config',
         'ADAPTATION_LAWS': 'config', 'CENTRE_LAYOUTS': 'config', 'SmnacOutput': 'records',
         'Smnac': 'controller', 'Learned': 'controller', 'STATE_FORMAT': 'controller',
         'PLAUSIBLE_FACTOR': 'controller', 'BACKENDS': 'backend',
         'default_backend': 'backend'}


def __getattr__(name: str) -> Any:
    """Return the public name ``name`` from its module (imported on first use)."""
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    value = getattr(import_module(f'{__name__}.{home}'), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
