# A run that left its bounds (nash_cl_ros.core.divergence): at simulated time `time` (s),
# the quantity `what` reached `value`, beyond its `bound`. `node` is the node that saw it.
float64 time
string what
float64 value
float64 bound
string node
