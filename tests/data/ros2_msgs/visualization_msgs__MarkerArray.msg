# source: https://docs.ros2.org/galactic/api/visualization_msgs/msg/MarkerArray.html (ros2/common_interfaces, galactic)
Marker[] markers
