"""Several carbot daemons in one simulated room, connected by nothing but the room (issue 8)."""
