cmake_minimum_required(VERSION 3.8)
project(argo_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(unique_identifier_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ObjectClassification.msg"
  "msg/TrackedObject.msg"
  "msg/TrackedObjectArray.msg"
  "msg/PredictedTrajectory.msg"
  "msg/ObjectForecast.msg"
  "msg/ForecastArray.msg"
  "msg/LaneSegment.msg"
  "msg/Centerline.msg"
  "srv/GetGroundHeight.srv"
  "srv/FilterPoints.srv"
  "srv/GetLanesInBox.srv"
  "srv/GetLanesContainingPoints.srv"
  "srv/GetNearestCenterline.srv"
  "srv/GetLaneSegments.srv"
  "srv/GetCandidateCenterlines.srv"
  "srv/ToCurvilinear.srv"
  "srv/FromCurvilinear.srv"
  "srv/GetLocalMap.srv"
  "srv/RenderBev.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs nav_msgs sensor_msgs unique_identifier_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
