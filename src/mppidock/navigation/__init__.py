"""Own-ship navigation from sensors: GNSS, compass, gyro, speed log and an EKF
(docs/navigation.md). Off unless ``Config.navigation.enabled`` (the ``realistic`` preset)."""

from mppidock.navigation.config import NavigationConfig

__all__ = ["NavigationConfig"]
