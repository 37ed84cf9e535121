# External force on one vehicle, published by the supervisor.
#
# The force is held constant over every control step from `step` to
# `last_step` inclusive, so that a constant (or zero) disturbance costs one
# message per window instead of one per step. In lockstep mode a vehicle does
# not compute step k+1 before it holds a disturbance covering step k.
#
# header.stamp is the time of `step` on the run's clock (see VehicleState);
# header.frame_id is the lane frame, "platoon".
std_msgs/Header header

# ID of the run (as in PlatoonConfig).
string run_id

# Vehicle the force acts on (1..N).
uint32 index
# First and last control step the force applies to.
uint64 step
uint64 last_step
# Force d_i [N] along the lane.
float64 force

# HMAC-SHA256 of every byte before this field (the serialized message, CDR
# encapsulation first), truncated to 16 bytes and keyed by the run's secret
# key; all zero where no key exists (the reference engine's bags). A reader
# believes only a message whose tag its key gives.
uint8[16] tag
