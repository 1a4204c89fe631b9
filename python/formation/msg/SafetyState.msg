# A robot's safety state: formation_msgs/msg/SafetyState.
# Published on /<ns>/formation/state when it changes, and once every
# communication.republish_interval_s (transient-local: a late joiner gets the last one).

# stamp: when the state was decided (CLOCK_REALTIME); frame_id: <ns>/base_link.
std_msgs/Header header

string mode          # the SafetyMode name: ok, coasting, leader_lost, velocity_stale,
                     # liveliness_lost, cmd_vel_timeout, driver_fault, shutdown
string reason        # why, in a few words ("" when mode is ok); a driver fault's error text
bool motors_enabled  # true while the driver runs with the motors confirmed healthy
