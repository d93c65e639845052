# Per-joint position bounds for the CDMP exogenous transform (Eq. 19-20).
# name, lower and upper have equal lengths; lower[i] < upper[i]; units rad (or m for prismatic joints).
std_msgs/Header header
string[] name
float64[] lower
float64[] upper
