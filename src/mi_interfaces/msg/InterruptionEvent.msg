# Algorithm 1 fired: a newly seen obstacle cut the current maneuver and the plan switched through
# a maneuver connection (or tried and failed).

std_msgs/Header header          # stamp: sim time of the decision; frame_id: world frame
bool success                    # true when a new plan was found and published
uint32 plan_id_before           # plan that was cut
uint32 plan_id_after            # plan that replaced it (= plan_id_before when not successful)
uint32 from_primitive           # maneuver being flown when interrupted (library index)
uint32 from_sample              # its sample at the switch
uint32 to_primitive             # maneuver entered through the connection
uint32 to_sample                # its sample at the switch
float64 t_ab                    # [s] eq. 1 distance of the connection used
uint32 connections_tried        # connections popped off the priority queue
float64 planning_time           # [s] wall time spent in the decision
uint32[] obstacle_ids           # obstacles that cut the current plan
string reason                   # human-readable cause
