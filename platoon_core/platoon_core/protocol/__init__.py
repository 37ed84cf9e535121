"""The run protocol without ROS: the supervisor's input scheduler, a vehicle's stepper, the control loop's
schedule and the supervisor's progress lines. The nodes are thin adapters of these.
"""
