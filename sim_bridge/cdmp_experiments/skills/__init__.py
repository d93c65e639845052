"""Skills from demonstrations over ROS 2 in the simulator (issue 26, the experiment): teach the node
a demonstration through ~/teach_skill, execute it through the ~/execute_skill action toward new
joint and Cartesian goals and durations, cancel one, check every trajectory and measured state
against the limits, and contrast the plain DMP of the same demonstration. `cli` says how."""
