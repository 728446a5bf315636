# A command to the robot: to a taught target, or home.
std_msgs/Header header
uint64 stream
uint64 seq
# GO_TO or GO_HOME.
string kind
# With GO_TO: the class index of the target.
uint32 target
