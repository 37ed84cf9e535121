# Everything needed to reinterpret a run offline. Published once by the
# supervisor on /platoon/config (reliable, transient_local) and recorded.
# header.stamp is the start of the run on its clock (0 in lockstep mode);
# header.frame_id is the lane frame, "platoon".
std_msgs/Header header

# Unique ID of the run; every state and disturbance message carries it.
string run_id
# Wall-clock time the supervisor started the run. Of two platoons started
# on one graph, the later one yields.
builtin_interfaces/Time started
# Version of the platoon software that produced the run.
string software_version

# Number of vehicles N (the virtual leader is not counted).
uint32 num_vehicles
# Velocity and position asymmetries h_p and h_Delta of the control law.
float64 hp
float64 hd
# Per-vehicle parameters, each of length N: velocity coupling r_i [N s/m],
# position coupling a_i [N/m], mass m_i [kg] and desired spacing to the
# predecessor spacing_i (delta_ref) [m].
float64[] r
float64[] a
float64[] m
float64[] spacing
# The control law, the vehicle model and the information topology (whom each
# vehicle reads), in the same syntax as the command line (e.g. "bidirectional",
# "acc:h=1.2,lambda=0.5"; "double-integrator", "lag:tau=0.5"; "bd", "pf"). A bag
# recorded without them ran the paper's law on the double integrator; one without
# the topology ran its law's own (bd for the paper's law, pf for acc).
string law
string dynamics
string topology

# "lockstep" or "realtime".
string mode
# Control period [s] and run length [s]; num_steps = round(duration / dt).
float64 dt
float64 duration
uint64 num_steps

# Scenario specifications, in the same syntax as the command line
# (e.g. "step:speed=1", "pulse:vehicle=3,force=1,start=0,width=1").
string leader
string disturbance
# Seed of every random choice of the run (noise, loss).
uint64 seed

# Lockstep flow control: the supervisor never runs more than `window` steps
# ahead of the slowest vehicle.
uint32 window
# Realtime mode only: per-link delay [ms] and loss probability [0, 1).
float64 delay_ms
float64 loss
# Lockstep only: the communication delay K [steps]. The inputs a vehicle's law
# receives over the link at step k (accelerations, control forces, the state of
# a vehicle it does not see) are those published for step max(k - K, 0); the
# gap and speed of its predecessor and follower are sensed at step k.
uint32 delay_steps
# The links' loss models, as --link gives them, joined by ";" (e.g. "none",
# "ge:p=0.01,r=0.2,loss_good=0,loss_bad=1;iid:p=0.5,from=0,to=3"); the last
# that names a link is its model. Seeded by `seed`: lockstep loses the same
# samples in every run of the same config. A bag recorded without it: none.
string link
# How a vehicle's radar errs on the position and speed of the vehicles next to
# it, as --sensor-noise gives it: "none", or "gauss:position=,speed=" (standard
# deviations [m, m/s]), seeded by `seed` as the links are. A bag recorded
# without it: none.
string sensor_noise
# The law a vehicle drives by while the oldest sample it holds over a link is
# more than fallback_after [s] old ("" for none), as --fallback gives it: one
# that reads only what a vehicle senses (e.g. "acc"). A bag recorded without
# them had none.
string fallback
float64 fallback_after
# What the run does when a vehicle's gap to the one ahead reaches 0:
# "continue" (the vehicles are points and pass through each other; the
# analysis names the collision) or "stop" (the run ends there: collided).
string on_collision
# Who cuts in, leaves or joins, and when, as --manoeuvre gives each, in time
# order, joined by ";" (e.g. "cut-in:at=10,ahead-of=3,gap=4;leave:at=20,vehicle=5");
# "" for none. Vehicles that enter are numbered N + 1, N + 2, ... in that order;
# a vehicle's states are recorded from the step it enters to the step it leaves.
# A bag recorded without it: none.
string manoeuvres

# HMAC-SHA256 of every byte before this field (the serialized message, CDR
# encapsulation first), truncated to 16 bytes and keyed by the run's secret
# key; all zero where no key exists (the reference engine's bags). A reader
# believes only a message whose tag its key gives.
uint8[16] tag
