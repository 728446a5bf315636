# What the predictor made of one frame: motion intention and the direction's class posteriors.
std_msgs/Header header
# The frame: its stream (one run of the sensor) and its number in it.
uint64 stream
uint64 seq
# Filtered posterior of the HMM's MOTION state, 0-1.
float64 p_motion
# True when MOTION is the more probable state.
bool motion
# Normalised class posteriors of this frame alone, one per class of the model, in class order.
float64[] posteriors
# The model's class names, in the same order.
string[] classes
