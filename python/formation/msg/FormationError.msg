# A follower's formation error against its slot: formation_msgs/msg/FormationError.
# Published on /<ns>/formation/error each period the leader's pose is known.
# The l-phi model of docs/conventions.md ("Leader-follower geometry", paper eq. 6).

# stamp: the control period's time (CLOCK_REALTIME); frame_id: the leader's body frame,
# <leader>/base_link, in which phi is measured.
std_msgs/Header header

string leader        # the leader's namespace (robot1)
float64 l_desired    # [m] desired distance between the centres (the slot's l_d)
float64 phi_desired  # [rad] desired direction of the follower seen from the leader, [0, 2*pi)
float64 l            # [m] estimated distance between the centres
float64 phi          # [rad] estimated direction of the follower in the leader's frame, [0, 2*pi)
float64 e_l          # [m] e_l = l_desired - l
float64 e_phi        # [rad] e_phi = wrap(phi_desired - phi), (-pi, pi]
