# One sample of the reference trajectory the controller tracks (world frame of the MotionPlan).

float64 time                # [s] plan time since the MotionPlan stamp
uint32 segment              # index into MotionPlan.segments
uint32 sample               # library sample index inside that segment's primitive
geometry_msgs/Point position  # [m] reference position (ENU)

# Non-invariant state of eq. 1, aerospace convention (FRD body, NED attitude); heading is
# the placed world heading.
float64 alpha               # [rad] angle of attack
float64 beta                # [rad] sideslip, positive wind from the right
float64 roll                # [rad] phi
float64 pitch               # [rad] theta
float64 heading             # [rad] psi, clockwise from north
float64 u                   # [m/s] body forward airspeed component
float64 roll_rate           # [rad/s] p (FRD)
float64 pitch_rate          # [rad/s] q (FRD)
float64 yaw_rate            # [rad/s] r (FRD)

# Feed-forward controls that flew this sample in the library (ControlSurfaces conventions).
float64 elevator            # [rad]
float64 aileron             # [rad]
float64 rudder              # [rad]
float64 throttle            # [-] 0..1
