# How far the aircraft is from the reference it tracks (controller output).

std_msgs/Header header          # stamp: sim time; frame_id: world frame
uint32 plan_id                  # plan being tracked
float64 reference_time          # [s] plan time of the reference sample
geometry_msgs/Vector3 position_error  # [m] reference minus aircraft position (ENU)
float64 position_error_norm     # [m]
float64 cross_track_error       # [m] horizontal distance to the reference path
float64 blend                   # [-] weight of L1 guidance in the blend, 0 = pure state feedback
float64[9] state_error          # reference minus aircraft [alpha beta phi theta psi u p q r], rad, m/s, rad/s
