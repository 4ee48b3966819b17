"""The link to the mobile base: a framed binary protocol over serial, and a ROS 2 adapter."""
