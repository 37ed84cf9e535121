"""ROS-free core of the platoon testbed.

Everything that defines the model of the paper lives here once: the parameter
checks, the local and vectorised control law, the matrices, the theory tools,
the scenarios, the reference simulator and the bag format. The ROS 2 nodes and
the analysis import it; none of it imports rclpy.
"""

__version__ = "0.1.0"
