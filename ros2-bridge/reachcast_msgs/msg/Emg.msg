# The raw-envelope sEMG of one frame of both armbands (reachcast's 100 Hz frames).
std_msgs/Header header
# The 8 electrodes of the upper arm's armband, then the 8 of the forearm's: envelope counts.
float64[16] envelope
