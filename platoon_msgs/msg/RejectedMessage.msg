# A message the recorder refused on one of the run's topics, kept in the bag's
# quarantine (/platoon/rejected) with why, so that the run's own topics hold
# only the run while the evidence stays. Written by the recorder, never
# published on the graph.
#
# header.stamp is when it came, on the run's clock (see VehicleState);
# header.frame_id is the lane frame, "platoon".
std_msgs/Header header

# The topic it came on, and why it was refused.
string topic
string reason

# Its bytes as they came (serialized CDR of the topic's type, or garbage).
uint8[] data
