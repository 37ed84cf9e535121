# Parameters of every node of one platoon run, written by `spawn_platoon.py --N 5 --hp 0.5 --run-id example --out runs --name example --write-params platoon_nodes/config/params.yaml --quiet`.
# On a ROS 2 install (platoon_msgs and platoon_nodes built in a colcon workspace):
#   ros2 launch platoon_nodes platoon.launch.py params_file:=params.yaml
# or, node by node (several vehicles share a process; any split of 1..5 works), every node given the run's
# key file (mode 0600; `umask 077; python3 -c 'import secrets; print(secrets.token_hex(32))' > run.key`):
#   export PLATOON_RUN_KEY_FILE=$PWD/run.key
#   ros2 run platoon_nodes supervisor --ros-args --params-file params.yaml
#   ros2 run platoon_nodes vehicle --indices 1-5 --ros-args --params-file params.yaml
# The bag goes to the supervisor's `bag` parameter, relative to where the supervisor starts.
"/platoon/supervisor":
  "ros__parameters":
    "run_id": "example"
    "software_version": "platoon 0.1.0"
    "num_vehicles": 5
    "hp": 0.5
    "hd": 0.0
    "r":
    - 1.0
    - 1.0
    - 1.0
    - 1.0
    - 1.0
    "a":
    - 1.0
    - 1.0
    - 1.0
    - 1.0
    - 1.0
    "m":
    - 1.0
    - 1.0
    - 1.0
    - 1.0
    - 1.0
    "spacing":
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    "mode": "lockstep"
    "dt": 0.05
    "duration": 30.0
    "num_steps": 600
    "law": "bidirectional"
    "dynamics": "double-integrator"
    "topology": "bd"
    "leader": "step:speed=1,initial=0,time=0"
    "disturbance": "none"
    "seed": 0
    "window": 8
    "delay_ms": 0.0
    "loss": 0.0
    "delay_steps": 0
    "link": "none"
    "sensor_noise": "none:position=0,speed=0"
    "fallback": ""
    "fallback_after": 0.5
    "on_collision": "continue"
    "manoeuvres": ""
    "bag": "runs/example"
    "liveness_timeout": 10.0
    "startup_timeout": 120.0
"/platoon/vehicle_1":
  "ros__parameters":
    "hp": 0.5
    "hd": 0.0
    "law": "bidirectional"
    "topology": "bd"
    "dt": 0.05
    "num_steps": 600
    "mode": "lockstep"
    "run_id": "example"
    "window": 8
    "delay_ms": 0.0
    "loss": 0.0
    "delay_steps": 0
    "link": "none"
    "sensor_noise": "none:position=0,speed=0"
    "fallback": ""
    "fallback_after": 0.5
    "seed": 0
    "manoeuvres": ""
    "num_vehicles": 5
    "dynamics": "double-integrator"
    "r": 1.0
    "a": 1.0
    "m": 1.0
    "spacing": 0.0
    "r_follower": 1.0
    "a_follower": 1.0
    "spacing_follower": 0.0
    "place": -0.0
    "neighbour_places":
    - 0.0
    - -0.0
    "neighbour_masses":
    - 1.0
    - 1.0
    "initial_position": 0.0
    "initial_velocity": 0.0
"/platoon/vehicle_2":
  "ros__parameters":
    "hp": 0.5
    "hd": 0.0
    "law": "bidirectional"
    "topology": "bd"
    "dt": 0.05
    "num_steps": 600
    "mode": "lockstep"
    "run_id": "example"
    "window": 8
    "delay_ms": 0.0
    "loss": 0.0
    "delay_steps": 0
    "link": "none"
    "sensor_noise": "none:position=0,speed=0"
    "fallback": ""
    "fallback_after": 0.5
    "seed": 0
    "manoeuvres": ""
    "num_vehicles": 5
    "dynamics": "double-integrator"
    "r": 1.0
    "a": 1.0
    "m": 1.0
    "spacing": 0.0
    "r_follower": 1.0
    "a_follower": 1.0
    "spacing_follower": 0.0
    "place": -0.0
    "neighbour_places":
    - -0.0
    - -0.0
    "neighbour_masses":
    - 1.0
    - 1.0
    "initial_position": 0.0
    "initial_velocity": 0.0
"/platoon/vehicle_3":
  "ros__parameters":
    "hp": 0.5
    "hd": 0.0
    "law": "bidirectional"
    "topology": "bd"
    "dt": 0.05
    "num_steps": 600
    "mode": "lockstep"
    "run_id": "example"
    "window": 8
    "delay_ms": 0.0
    "loss": 0.0
    "delay_steps": 0
    "link": "none"
    "sensor_noise": "none:position=0,speed=0"
    "fallback": ""
    "fallback_after": 0.5
    "seed": 0
    "manoeuvres": ""
    "num_vehicles": 5
    "dynamics": "double-integrator"
    "r": 1.0
    "a": 1.0
    "m": 1.0
    "spacing": 0.0
    "r_follower": 1.0
    "a_follower": 1.0
    "spacing_follower": 0.0
    "place": -0.0
    "neighbour_places":
    - -0.0
    - -0.0
    "neighbour_masses":
    - 1.0
    - 1.0
    "initial_position": 0.0
    "initial_velocity": 0.0
"/platoon/vehicle_4":
  "ros__parameters":
    "hp": 0.5
    "hd": 0.0
    "law": "bidirectional"
    "topology": "bd"
    "dt": 0.05
    "num_steps": 600
    "mode": "lockstep"
    "run_id": "example"
    "window": 8
    "delay_ms": 0.0
    "loss": 0.0
    "delay_steps": 0
    "link": "none"
    "sensor_noise": "none:position=0,speed=0"
    "fallback": ""
    "fallback_after": 0.5
    "seed": 0
    "manoeuvres": ""
    "num_vehicles": 5
    "dynamics": "double-integrator"
    "r": 1.0
    "a": 1.0
    "m": 1.0
    "spacing": 0.0
    "r_follower": 1.0
    "a_follower": 1.0
    "spacing_follower": 0.0
    "place": -0.0
    "neighbour_places":
    - -0.0
    - -0.0
    "neighbour_masses":
    - 1.0
    - 1.0
    "initial_position": 0.0
    "initial_velocity": 0.0
"/platoon/vehicle_5":
  "ros__parameters":
    "hp": 0.5
    "hd": 0.0
    "law": "bidirectional"
    "topology": "bd"
    "dt": 0.05
    "num_steps": 600
    "mode": "lockstep"
    "run_id": "example"
    "window": 8
    "delay_ms": 0.0
    "loss": 0.0
    "delay_steps": 0
    "link": "none"
    "sensor_noise": "none:position=0,speed=0"
    "fallback": ""
    "fallback_after": 0.5
    "seed": 0
    "manoeuvres": ""
    "num_vehicles": 5
    "dynamics": "double-integrator"
    "r": 1.0
    "a": 1.0
    "m": 1.0
    "spacing": 0.0
    "r_follower": 0.0
    "a_follower": 0.0
    "spacing_follower": 0.0
    "place": -0.0
    "neighbour_places":
    - -0.0
    "neighbour_masses":
    - 1.0
    "initial_position": 0.0
    "initial_velocity": 0.0
