"""Closed-loop primitive tracking: eq. 2 state feedback blended with L1 guidance; its node."""
