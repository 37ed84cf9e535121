"""What every wing shares: the one error of bad input, the one YAML loader, a run's field rules and exit
codes, and the machine's side of a run (its directory, its ROS domain, its child processes).
"""
