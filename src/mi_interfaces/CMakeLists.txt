cmake_minimum_required(VERSION 3.16)
project(mi_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

# The pip wheels' include directories (cmake/wheel_include_dirs.cmake); no-op on a ROS install
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
include(cmake/wheel_include_dirs.cmake)
fix_wheel_include_dirs(builtin_interfaces std_msgs geometry_msgs)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ControlSurfaces.msg"
  "msg/AircraftState.msg"
  "msg/Obstacle.msg"
  "msg/ObstacleArray.msg"
  "msg/PrimitiveSegment.msg"
  "msg/ReferenceSample.msg"
  "msg/MotionPlan.msg"
  "msg/InterruptionEvent.msg"
  "msg/FdmStatus.msg"
  "msg/TrackingError.msg"
  "msg/LockstepAck.msg"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
