# formation_msgs/msg/Plan: what a robot shares beyond its velocity, on /<ns>/formation/plan
# (apps/idl/RosMsgs.idl, Plan_; formation::Plan in cpp/include/formation/plan.hpp).
std_msgs/Header header
float64 v         # [m/s] velocity of the plan's first period
float64 omega     # [rad/s]
float64 accel     # [m/s^2] after the first period (and after `hold` periods)
float64 alpha     # [rad/s^2]
float64 v_lo      # [m/s] bounds of the speed over the plan
float64 v_hi
float64 omega_lo  # [rad/s] bounds of the turn rate over the plan
float64 omega_hi
float64 period    # [s] the sender's control period
uint16 steps      # periods the plan covers, >= 1
uint16 hold       # periods the first velocity is held before the accelerations start
