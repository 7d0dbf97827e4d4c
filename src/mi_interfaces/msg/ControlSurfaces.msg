# Control surface deflections and throttle commanded to (or applied by) the Drift flight model.
# Sign conventions are the aerospace ones of Beard & McLain, "Small Unmanned Aircraft" (2012), sec. 4.
# Deflections beyond the limits are clamped by the flight model, which counts and warns about them.

float64 ELEVATOR_LIMIT = 0.4363  # [rad] +-25 deg mechanical limit
float64 AILERON_LIMIT = 0.4363   # [rad] +-25 deg mechanical limit
float64 RUDDER_LIMIT = 0.4363    # [rad] +-25 deg mechanical limit
float64 THROTTLE_MIN = 0.0       # [-] motor off
float64 THROTTLE_MAX = 1.0       # [-] full thrust (thrust/weight 0.3 at zero airspeed)

std_msgs/Header header  # stamp: sim time the command is for; frame_id unused
uint64 step             # AircraftState.step this command answers (lockstep pacing), 0 if none
float64 elevator        # [rad] positive = trailing edge down = nose-down pitching moment
float64 aileron         # [rad] positive = right aileron up / left down = right-wing-down roll moment
float64 rudder          # [rad] positive = trailing edge left = nose-left yawing moment
float64 throttle        # [-] 0..1, fraction of maximum thrust
