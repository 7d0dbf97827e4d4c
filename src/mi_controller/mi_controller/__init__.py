"""Closed-loop primitive tracking controller: eq. 2 state feedback blended with L1 guidance, and its node."""
