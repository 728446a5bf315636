# One trial of a session's protocol, as `reachcast export` writes it: the target it went to and
# the frames of its parts. Frames are numbered as the `seq` of the session's Emg messages; a part
# is [first frame, one past its last], or empty when the session does not know it. Stamped with
# the trial's first known frame.
std_msgs/Header header
# The target's class index, and its name.
uint32 target
string target_name
# The forward movement (home to target), the backward one, and in a recorded session the window
# from the cue to reach to the cue back home.
uint64[<=2] forward
uint64[<=2] backward
uint64[<=2] cued
