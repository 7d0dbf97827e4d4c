# A plan of the Maneuver Automaton: primitives placed in the world and the sampled reference
# trajectory the controller tracks. World frame: header.frame_id ("map", ENU).

std_msgs/Header header          # stamp: sim time at plan time 0; frame_id: world frame
uint32 plan_id                  # increases with every new plan of a planner run
string library_id               # content hash of the primitive library the ids refer to
float64 sample_period           # [s] spacing of `samples`
bool reaches_goal               # true when the plan ends past the goal line
PrimitiveSegment[] segments     # the primitive sequence, in flight order
ReferenceSample[] samples       # reference trajectory, evenly spaced from time 0
