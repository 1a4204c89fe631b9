# One mark a robot's camera found in a frame: formation_msgs/msg/Detection.
# Published on /<ns>/formation/detection, one message per mark per frame.
# Frames and units follow docs/conventions.md ("Camera", "Leader-follower geometry").

# stamp: when the frame was taken (the robot's CLOCK_REALTIME at the period's grab);
# frame_id: the camera's body frame, <ns>/camera_<camera> (origin at the optical centre,
# x along the optical axis projected on the floor, y left, z up).
std_msgs/Header header

uint8 camera      # index of the camera in the robot's config (cameras[i])
int32 id          # the mark's decoded ID (the robot it is printed on)
float64 distance  # [m] horizontal distance from the optical centre to the mark's axis
float64 bearing   # [rad] direction of the mark's axis in the camera frame, CCW positive, (-pi, pi]
float64 azimuth   # [rad] direction of the camera seen from the marked robot, read from the mark, [0, 2*pi)
float64 quality   # [1] the detector's confidence in this read, 0 (worst) .. 1 (best)
