# A command for the robot from any ROS 2 node: home, or to a taught target. The robot PC's bridge
# hands it to the FSM, which sends it with the checks of its own commands: a taught target, fresh,
# a robot that is not faulted, and a target only while the FSM is at HOME or ON_TARGET.
# Stamp it (the bridge refuses a zero stamp and one more than a second away from its own clock).
std_msgs/Header header
# GO_TO or GO_HOME.
string kind
# With GO_TO: the target's class name, one of the model's (a Prediction's classes).
string target
