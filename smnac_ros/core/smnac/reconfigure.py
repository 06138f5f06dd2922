"""
A running SMNAC given new settings: what it keeps of what it has learned, decided here.

Each :class:`~smnac_ros.core.smnac.config.SmnacConfig` field says in its
:class:`~smnac_ros.core.smnac.config.Setting` what a change of it resets
(:class:`~smnac_ros.core.smnac.config.Resets`); the nominal model ``nominal_theta``, which
is not a field, is the target of the prediction-error regression, so a new one resets the
regression. :func:`what_resets` reads that for a change, :func:`reconfigure` builds the
controller of the new settings and carries over what may be kept. Both use the public
interface of :class:`~smnac_ros.core.smnac.Smnac` only (``config``, ``nominal_theta``,
``state_dict``, ``load_state_dict``) and :func:`smnac_ros.core.loop.make_controller`.
"""

from __future__ import annotations

import numpy as np

from smnac_ros.core.loop import make_controller
from smnac_ros.core.model import Theta
from smnac_ros.core.smnac.config import Resets, settings, SmnacConfig
from smnac_ros.core.smnac.controller import Smnac

__all__ = ['reconfigure', 'what_resets', 'changed_settings', 'INFORMATION', 'NOMINAL_RESETS']

#: the least squares' part of a learned state (:meth:`Smnac.state_dict`; the bank of ramp
#: models' too): what a change of the regression drops
INFORMATION = ('R', 'eps2', 'eps2_start', 'eps2_learned', 'p0', 'bank')

#: what a new nominal model resets: the regression, whose target f_nom(x) it is
NOMINAL_RESETS = Resets.REGRESSION


def changed_settings(old: SmnacConfig, new: SmnacConfig) -> list[str]:
    """Return the names of the fields whose value differs between ``old`` and ``new``."""
    return [name for name in settings() if getattr(old, name) != getattr(new, name)]


def what_resets(old: Smnac, config: SmnacConfig, nominal_theta: Theta) -> Resets:
    """
    Return what the controller ``old`` forgets when it gets ``config`` and ``nominal_theta``.

    The most any changed setting resets (:class:`Resets`), ``Resets.INTEGRATORS`` when
    nothing changed: the controller is rebuilt all the same.
    """
    levels = [settings()[name].resets for name in changed_settings(old.config, config)]
    if tuple(nominal_theta.as_tuple()) != tuple(old.nominal_theta.as_tuple()):
        levels.append(NOMINAL_RESETS)
    return max(levels, key=lambda r: r.rank, default=Resets.INTEGRATORS)


def reconfigure(old: Smnac, config: SmnacConfig, nominal_theta: Theta, adapt: bool) -> Smnac:
    """
    Return a controller of ``config`` and ``nominal_theta`` that keeps what ``old`` may keep.

    By :func:`what_resets`: ``INTEGRATORS``, the new controller has what ``old`` learned
    (the weights, centres, spreads, PI gains, g^ clipped into the new ``[g_min, g_max]``,
    everything projected onto the new bounds) and the least squares' information, so
    learning goes on where it was; ``REGRESSION``, the same without the information
    (:data:`INFORMATION`), learning goes on from the prior around what was learned;
    ``EVERYTHING``, a new controller at the nominal start. In every case its integrators and
    its dx_ref/dt filter start again. ``old`` is left as it was.

    Raises
    ------
    StateFileError
        what ``old`` learned does not fit ``config`` (cannot happen for a change that keeps
        the shape, i.e. below ``EVERYTHING``).

    """
    level = what_resets(old, config, nominal_theta)
    new = make_controller('smnac', nominal_theta, config, bool(adapt), backend=old.backend)
    if level is Resets.EVERYTHING:
        return new
    learned = old.state_dict()
    learned['theta_g'] = np.clip(learned['theta_g'], config.g_min, config.g_max).tolist()
    if level is Resets.REGRESSION:
        # the information describes a regression this changes (its target f_nom or its basis
        # xi(x)): learning goes on from the prior
        for key in INFORMATION:
            learned.pop(key, None)
    new.load_state_dict(learned, 'learned state')
    return new
