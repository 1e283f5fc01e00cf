"""mppidock: MPPI docking of a fully actuated surface vessel from LiDAR scans."""

__version__ = "0.1.0"
