# source: https://docs.ros.org/en/rolling/p/std_msgs/interfaces/msg/Header.html (ros2/common_interfaces, rolling; the same text on the galactic and foxy pages)
# Standard metadata for higher-level stamped data types.
# This is generally used to communicate timestamped data
# in a particular coordinate frame.

# Two-integer timestamp that is expressed as seconds and nanoseconds.
builtin_interfaces/Time stamp

# Transform frame with which this data is associated.
string frame_id
