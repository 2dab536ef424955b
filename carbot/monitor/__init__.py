"""The laptop's view of the swarm: every car's latest telemetry (`carbot monitor`)."""
