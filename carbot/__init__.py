"""carbot: communication-free, index-free formation control for lidar RC cars."""

__version__ = "0.1.0"
