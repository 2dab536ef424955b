"""The carbot service: lidar -> perception -> formation controller -> drive, as one asyncio daemon."""
