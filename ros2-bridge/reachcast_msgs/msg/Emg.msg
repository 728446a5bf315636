# The raw-envelope sEMG of one frame of both armbands (reachcast's 100 Hz frames).
std_msgs/Header header
# The frame: its stream (one run of the sensor) and its number in it, for a receiver to tell a
# lost frame from a late one.
uint64 stream
uint64 seq
# The 8 electrodes of the upper arm's armband, then the 8 of the forearm's: envelope counts.
float64[16] envelope
