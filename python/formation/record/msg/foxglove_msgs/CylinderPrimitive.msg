# Flat faces perpendicular to the pose's z axis; size is the bounding box
geometry_msgs/Pose pose
geometry_msgs/Vector3 size
float64 bottom_scale
float64 top_scale
foxglove_msgs/Color color
