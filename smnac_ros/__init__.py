"""
smnac_ros: sliding mode neuro-adaptive control (SMNAC) of a Pioneer-style robot on ROS 2.

References
----------
F. G. Rossomando, C. Soria, R. Carelli, "Sliding Mode Neuro Adaptive Control in Trajectory
Tracking for Mobile Robots", J. Intell. Robot. Syst., 2013.

"""

__version__ = '0.1.0'
