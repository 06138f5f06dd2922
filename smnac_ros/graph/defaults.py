"""
The default scenario of ``smnac demo`` (retune it here; the demo's help and the tests follow).

One where learning matters: the simulated robot starts as the nominal Pioneer 2DX (what the
SMNAC believes), Sw1 goes on at :data:`DEFAULT_SWITCH_AT`, and at
:data:`DEFAULT_LOAD_CHANGE_TIME` the robot picks up a payload (theta1 and theta2 times
:data:`DEFAULT_LOAD_FACTOR`).
"""

from __future__ import annotations

__all__ = [
    'DEFAULT_CONTROL_PERIOD',
    'DEFAULT_DURATION',
    'DEFAULT_LOAD_CHANGE_TIME',
    'DEFAULT_LOAD_FACTOR',
    'DEFAULT_ROBOT',
    'DEFAULT_SWITCH_AT',
    'DEFAULT_TIME_SCALE',
    'DEFAULT_TRAJECTORY',
]

#: the simulated robot before the payload change: the nominal 2DX, what the SMNAC believes
DEFAULT_ROBOT = 'pioneer2dx'
DEFAULT_TRAJECTORY = 'figure8'
#: sim-time seconds: four laps of the figure eight at time scale 2
DEFAULT_DURATION = 160.0
#: Sw1 puts the SMNAC in the loop here (s)
DEFAULT_SWITCH_AT = 40.0
#: the robot picks up a payload here (s), after Sw1: the SMNAC must learn the new robot
DEFAULT_LOAD_CHANGE_TIME = 80.0
#: the payload multiplies theta1 and theta2 (mass and inertia terms) by this
DEFAULT_LOAD_FACTOR = 3.0
#: a real Pioneer's control period (s)
DEFAULT_CONTROL_PERIOD = 0.1
#: the figure eight twice as fast as Eq. 57 (0.28 m/s at most): where the payload shows
DEFAULT_TIME_SCALE = 2.0
