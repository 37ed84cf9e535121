"""ROS-free core of the platoon testbed, in wings; each imports only the wings above it in this list.

* :mod:`.common`: the error of bad input, the YAML rules, a run's field rules, directories, domains, processes;
* :mod:`.model`: parameters, laws, vehicle dynamics, their written form, matrices and theory;
* :mod:`.graph`: the graph contract (topics, types, QoS, lead bounds) and the messages' encoding;
* :mod:`.bag`: rosbag2 bags in MCAP, written, read, salvaged and replayed;
* :mod:`.scenarios`: the leader's motion and the disturbances, also from a recorded bag;
* :mod:`.run`: a run's checked configuration, the reference engine and its bag;
* :mod:`.protocol`: the run protocol of the supervisor and of one vehicle;
* :mod:`.cli`: the run's command-line flags, shared by the tools;
* :mod:`.study`: metrics, fits, the paper's claims, reports and sweeps.

The ROS 2 nodes (``platoon_nodes``) and the tools adapt it; none of it imports rclpy.
"""

__version__ = "0.1.0"
