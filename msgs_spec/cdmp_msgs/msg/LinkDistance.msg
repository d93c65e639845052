# Closest points between one robot link and one obstacle (input of the link coupling term, Eq. 8-12).
string link_name                      # URDF link name
string obstacle_id                    # "<marker ns>/<marker id>" of the obstacle in /cdmp/obstacles
float64 distance                      # signed distance [m]; negative = penetration
geometry_msgs/Point point_on_link     # closest point on the link, world frame [m]
geometry_msgs/Point point_on_link_local  # the same point in the link frame [m]
geometry_msgs/Point point_on_obstacle # closest point on the obstacle, world frame [m]
geometry_msgs/Vector3 normal          # unit vector, world frame, from the obstacle towards the link
