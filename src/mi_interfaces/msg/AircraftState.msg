# State of the aircraft as integrated by the flight dynamics model.
# World frame: header.frame_id ("map"), ENU (x east, y north, z up); body frame: child_frame_id
# ("base_link"), FLU (x forward, y left, z up), as REP-103. The model integrates in NED/FRD
# internally; the conversion lives only in mi_fdm/frames.py.

std_msgs/Header header                 # stamp: sim time of this state; frame_id: world frame
string child_frame_id                  # body frame name
uint64 step                            # integration step index since the model was reset

geometry_msgs/Point position           # [m] centre of gravity in the world frame (ENU)
geometry_msgs/Vector3 velocity         # [m/s] inertial velocity in the world frame (ENU)
geometry_msgs/Quaternion orientation   # rotation from the world frame (ENU) to the body frame (FLU)
geometry_msgs/Vector3 angular_velocity # [rad/s] body rates about the body axes (FLU)

# Aerospace angles of the same attitude (3-2-1 Euler of FRD body relative to NED), as the paper uses.
float64 roll                           # [rad] phi, positive right wing down, (-pi, pi]
float64 pitch                          # [rad] theta, positive nose up, [-pi/2, pi/2]
float64 heading                        # [rad] psi, clockwise from north, (-pi, pi]
float64 roll_rate                      # [rad/s] p, FRD body roll rate (positive right wing down)
float64 pitch_rate                     # [rad/s] q, FRD body pitch rate (positive nose up)
float64 yaw_rate                       # [rad/s] r, FRD body yaw rate (positive nose right)

float64 alpha                          # [rad] angle of attack, positive relative wind from below
float64 beta                           # [rad] sideslip, positive relative wind from the right
float64 airspeed                       # [m/s] true airspeed
float64 u                              # [m/s] body forward velocity relative to the air (FRD x)

ControlSurfaces surfaces               # actuator positions after rate and deflection limits
