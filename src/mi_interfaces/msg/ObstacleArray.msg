# The obstacles known so far (everything the range sensor has seen, remembered).

std_msgs/Header header        # stamp: sim time of the latest detection; frame_id: world frame ("map")
float64 sensing_range         # [m] detection radius of the sensor that produced this map
uint32 revision               # increases each time the set of known obstacles grows
Obstacle[] obstacles          # known obstacles, ordered by id
