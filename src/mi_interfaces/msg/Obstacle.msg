# One obstacle of an obstacle field: a vertical cylinder (circle) or a vertical wall (line segment),
# unbounded in height. Coordinates in the world frame of the enclosing ObstacleArray ("map", ENU).

uint8 CIRCLE = 0
uint8 SEGMENT = 1

uint32 id                   # stable id within the field; a re-sent obstacle keeps its id
uint8 type                  # CIRCLE or SEGMENT
geometry_msgs/Point center  # [m] circle centre (CIRCLE only; z ignored)
float64 radius              # [m] circle radius, > 0 (CIRCLE only)
geometry_msgs/Point start   # [m] first end point of the wall (SEGMENT only; z ignored)
geometry_msgs/Point end     # [m] second end point of the wall (SEGMENT only; z ignored)
