# All link-obstacle closest points at one instant (header.stamp = time of that state on the publisher's
# clock (the sim bridge's live simulation runs in real time), frame_id = "world"). One entry per
# (monitored link, obstacle) pair within the publisher's search radius.
std_msgs/Header header
LinkDistance[] distances
