"""mppidock.perception: LiDAR scan -> dock estimate (detector + tracker).

The controller knows the dock only through this package. ``DockConfig`` supplies the nominal
dimensions (width, depth, wall thickness, entry offset); its pose is never read here.

``detect_dock(scan, dock, config)`` reads one scan; ``DockPerception(dock, config)`` tracks
the dock over scans (``update(scan)``, ``predict(t)``, ``reset()``). Both return a
:class:`DockEstimate` in the world frame (``in_vessel_frame(pose)`` for the vessel frame).
``PerceptionConfig.method`` selects the robust chain (default) or the paper's.
"""

from mppidock.perception.config import PerceptionConfig
from mppidock.perception.detector import detect_dock
from mppidock.perception.estimate import DockEstimate, clearance_to_segments
from mppidock.perception.tracker import DockPerception

__all__ = ["PerceptionConfig", "DockEstimate", "DockPerception", "detect_dock",
           "clearance_to_segments"]
