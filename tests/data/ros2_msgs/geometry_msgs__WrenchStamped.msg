# source: https://docs.ros.org/en/jazzy/p/geometry_msgs/msg/WrenchStamped.html (ros2/common_interfaces, jazzy)
# A wrench with reference coordinate frame and timestamp
std_msgs/Header header
Wrench wrench
