"""The carbot service: the daemon that runs one car, and its plumbing to systemd."""
