"""The only code that imports the hardware libraries (rplidar, pigpio)."""
