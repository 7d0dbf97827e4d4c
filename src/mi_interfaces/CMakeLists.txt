cmake_minimum_required(VERSION 3.16)
project(mi_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

# Workaround for the ROS 2 wheels from PyPI (see README, "Building against the pip wheels"):
# their exported <pkg>__rosidl_generator_py targets name the Python include directory of the
# machine that built the wheels. Replace any include directory that does not exist here with the
# local Python's. On a normal ROS 2 install every path exists and nothing changes.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
foreach(_dep builtin_interfaces std_msgs geometry_msgs)
  set(_target ${_dep}::${_dep}__rosidl_generator_py)
  if(TARGET ${_target})
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(_dirs)
      set(_fixed "")
      set(_changed FALSE)
      foreach(_dir IN LISTS _dirs)
        if(EXISTS "${_dir}")
          list(APPEND _fixed "${_dir}")
        else()
          list(APPEND _fixed ${Python3_INCLUDE_DIRS})
          set(_changed TRUE)
        endif()
      endforeach()
      if(_changed)
        list(REMOVE_DUPLICATES _fixed)
        set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
        message(STATUS "mi_interfaces: replaced missing include directories of ${_target}")
      endif()
    endif()
  endif()
endforeach()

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
