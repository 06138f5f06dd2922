# Reference trajectory of point h (figure eight of Eq. 57 by default).
reference_publisher:
  ros__parameters:
    trajectory: figure8     # figure8, ellipse, circle, file
    trajectory_file: ''     # CSV with header t,x,y and optional vx,vy
    time_scale: 1.0
    rate: 20.0              # Hz
    horizon: 0.0            # > 0: publish points this far ahead (s) as a horizon
