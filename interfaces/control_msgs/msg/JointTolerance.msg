# The tolerated error of one joint of a trajectory (0: no tolerance given, a negative
# value: no limit), in the joint's units.
string name
float64 position
float64 velocity
float64 acceleration
