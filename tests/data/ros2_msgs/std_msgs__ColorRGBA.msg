# source: ros2/common_interfaces std_msgs/msg/ColorRGBA.msg at commit 3450d09c01ee014a4b53ec75c0968675496cab8f
float32 r
float32 g
float32 b
float32 a 1
