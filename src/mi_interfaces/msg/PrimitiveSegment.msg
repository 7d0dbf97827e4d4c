# One motion primitive of a plan, placed in the world by the symmetry group (translation + yaw).
# The primitive's own samples are relative to its start; world = origin + Rz(yaw) * relative.

uint8 TRIM = 0              # steady trim held for `duration`
uint8 MANEUVER = 1          # library maneuver (trim to trim)
uint8 FIGHTER = 2           # basic fighter maneuver (loop, Immelmann, barrel roll)

uint8 kind                  # TRIM, MANEUVER or FIGHTER
uint32 primitive_id         # index of the trim (kind TRIM) or maneuver (otherwise) in the library
string name                 # human-readable primitive name, e.g. "turn_r30_v22 -> level_v22"
uint32 first_sample         # first library sample flown (> 0 when entered through a connection)
uint32 last_sample          # last library sample flown (inclusive)
float64 start_time          # [s] plan time at which the segment begins (since MotionPlan stamp)
float64 duration            # [s] time spent in the segment
geometry_msgs/Point origin  # [m] world position (ENU) of the primitive frame's origin
float64 heading             # [rad] heading of the primitive frame, clockwise from north (aerospace)
uint32 start_trim           # trim index the segment starts compatible with
uint32 end_trim             # trim index the segment ends in
float64 connection_t_ab     # [s] eq. 1 distance of the connection that entered it, 0 if none
