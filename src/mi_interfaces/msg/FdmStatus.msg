# Health of the flight dynamics model node.

uint8 RUNNING = 0
uint8 DIVERGED = 1              # state became non-finite; integration stopped
uint8 GROUND_CONTACT = 2        # altitude reached the ground; integration stopped
uint8 FAILSAFE = 3              # command timeout: flying the failsafe controls

std_msgs/Header header          # stamp: sim time
uint8 status                    # one of the constants above
string message                  # human-readable detail
uint64 step                     # integration step index
uint64 commands_received        # ControlSurfaces messages received
uint64 commands_rejected        # dropped (non-finite values)
uint64 commands_clamped         # accepted after clamping out-of-range values
uint64 lockstep_timeouts        # lockstep steps advanced without an answering command
