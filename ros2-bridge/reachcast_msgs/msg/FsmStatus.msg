# One step of the decision state machine (published for every frame).
std_msgs/Header header
uint64 stream
uint64 seq
# HOME, EVIDENCE_ACCUMULATION, SEND_COMMAND, ON_TARGET or BACK_MOVEMENT.
string from_state
string to_state
# Samples accumulated since the movement's onset, the prediction so far (class index) and C_r.
uint32 samples
uint32 prediction
float64 ratio
