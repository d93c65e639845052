# All link-obstacle closest points at one instant (header.stamp = simulation time, frame_id = "world").
std_msgs/Header header
LinkDistance[] distances
