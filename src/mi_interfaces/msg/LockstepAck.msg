# A node has finished processing one AircraftState (lockstep pacing: the FDM node integrates the
# next step only once every node it waits for has answered the current one).

std_msgs/Header header   # stamp: sim time of the state answered
string node              # name of the answering node, e.g. "mi_planner"
uint64 step              # AircraftState.step answered
uint32 revision          # what the node holds after that state: the sensor's ObstacleArray.revision,
                         # the planner's MotionPlan.plan_id in force (0: none yet)
