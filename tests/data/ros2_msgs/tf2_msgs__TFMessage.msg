# source: https://docs.ros2.org/galactic/api/tf2_msgs/msg/TFMessage.html (ros2/geometry2, galactic; unchanged since ROS 1)
geometry_msgs/TransformStamped[] transforms
