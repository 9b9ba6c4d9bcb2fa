# A weld seam found in one sweep (issue 19). Lengths in metres, angles in radians (REP 103).

# Frame of the seam (normally wrist_link {W}, or base_link {B}) and the last scan's time.
std_msgs/Header header

# Joint type: fillet, corner, lap, butt, lug, v_groove.
string joint_type
# Confidence of the type, 0..1, and the type scores it was chosen from (same order).
float64 confidence
string[] candidate_types
float64[] candidate_scores

# The seam line: a point on it (the middle of its extent) and its unit direction. fillet,
# corner, lug: the two plates' intersection; lap: the upper plate's edge; butt: the gap's
# centre line; v_groove: the root line (the groove's bottom, under its centre).
geometry_msgs/Point point
geometry_msgs/Vector3 direction
# The stretch of the line both plates were seen along (lug: the lug's foot).
geometry_msgs/Point start
geometry_msgs/Point end
# Covariance of (point x, y, z, direction x, y, z), row-major 6x6 (m^2, m rad, rad^2); the
# point's part is its error, the direction's that of a unit vector (rank 2).
float64[36] covariance
# rms direction error (rad) and rms position error across the line (m), from the covariance.
float64 direction_sd
float64 position_sd

# Opening angle between the plates (fillet, corner, lug) or of the groove (v_groove; NaN
# otherwise), butt gap or V-groove root gap and lap step (m; NaN where the type has none).
float64 opening_angle
float64 gap
float64 step

# The two plates (fillet/corner/lug: base plate first; lap: lower, upper; butt: either side).
Plane[] planes

# The torch: z its axis pointing at the seam (along the plates' bisector for a fillet: the
# work angle), x the travel direction along the seam, tilted by the travel angle.
geometry_msgs/Pose torch

# What the detector noted (plates set aside as too small or thin, ...).
string message
float64 compute_time
