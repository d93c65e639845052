cmake_minimum_required(VERSION 3.8)
project(cdmp_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/JointLimits.msg"
  "msg/LinkDistance.msg"
  "msg/LinkDistanceArray.msg"
  "msg/LearningProgress.msg"
  "srv/LearnPI2.srv"
  "srv/ExecuteRollout.srv"
  "msg/SkillGoal.msg"
  "srv/TeachSkill.srv"
  "srv/ListSkills.srv"
  "srv/DeleteSkill.srv"
  "action/ExecuteSkill.action"
  "action/LearnPI2.action"
  DEPENDENCIES std_msgs geometry_msgs trajectory_msgs sensor_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
