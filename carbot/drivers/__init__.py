"""Adapters to the car's hardware: the only code that imports rplidar or pigpio."""
