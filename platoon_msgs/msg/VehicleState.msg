# State of one vehicle of the platoon (or of the virtual leader, index 0) at
# one control step. SI units; x runs along the lane in the direction of travel
# (REP 103).
#
# header.stamp is the time of the step on the run's clock: the simulation
# clock t = step * dt in lockstep mode (as on /clock), the wall clock in
# realtime mode. header.frame_id is the lane frame, "platoon".
std_msgs/Header header

# ID of the run (as in PlatoonConfig), so that a node never mixes two runs.
string run_id

# 0 = virtual leader, 1..N = vehicles from the front.
uint32 index
# Control step k of this state.
uint64 step

# Position x_i(t_k) [m], velocity v_i(t_k) [m/s].
float64 position
float64 velocity

# The inputs held over the sampling interval [t_{k-1}, t_k) that led to this
# state (all zero at step 0): acceleration (F_i + d_i) / m_i [m/s^2],
# control force F_i [N] and disturbance force d_i [N].
float64 acceleration
float64 control_force
float64 disturbance

# Spacing error Delta_i = x_{i-1} - x_i - spacing_i [m] that the controller
# used for that interval, i.e. evaluated at t_{k-1} (0 for the leader and at
# step 0).
float64 spacing_error

# What the links gave the controller for that interval: the age [s] of the
# oldest sample its law used over a link (0 over perfect links without delay,
# and for the leader), and the law it drove by: 0 its own (PlatoonConfig.law),
# 1 its fallback (PlatoonConfig.fallback), taken because that age exceeded
# fallback_after.
float64 link_age
uint32 law_in_use

# HMAC-SHA256 of every byte before this field (the serialized message, CDR
# encapsulation first), truncated to 16 bytes and keyed by the run's secret
# key; all zero where no key exists (the reference engine's bags). A reader
# believes only a message whose tag its key gives.
uint8[16] tag
