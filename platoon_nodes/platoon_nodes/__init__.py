"""ROS 2 nodes of the platoon testbed: thin shells around :mod:`platoon_core`."""
