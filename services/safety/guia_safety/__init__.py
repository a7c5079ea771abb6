"""The base's own safety layer, pure (time passed in, no transport): the collision
monitor (`monitor`, `zones`, `params`) and the setpoint leases (`lease`).
See services/safety/README.md."""
