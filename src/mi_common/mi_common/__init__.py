"""The ground floor every package stands on: node runtime, file helpers, frames, base errors,
the primitive library's file identity and the AircraftState / ControlSurfaces codec."""
