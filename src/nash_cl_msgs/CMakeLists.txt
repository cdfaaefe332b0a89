cmake_minimum_required(VERSION 3.8)
project(nash_cl_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/State.msg"
  "msg/Control.msg"
  "msg/ActorWeights.msg"
  "msg/ActorWeightsBundle.msg"
  "msg/LearningDiagnostics.msg"
  "msg/GameStatus.msg"
  "msg/Divergence.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
