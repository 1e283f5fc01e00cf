"""Error codes of the docking procedure, numbered as the ROS 2 Nav2 docking server numbers
them (``opennav_docking``'s ``DockRobot`` / ``UndockRobot`` result codes; docs/procedure.md,
"Error codes").

==================  =====  ====================================================
name                code   meaning here
==================  =====  ====================================================
NONE                0      no error: the task succeeded
DOCK_NOT_IN_DB      901    the dock id asked for is not in the dock database
DOCK_NOT_VALID      902    the berth's entry cannot be docked by this vessel
FAILED_TO_STAGE     903    the staging pose was not reached in ``max_staging_time``
FAILED_TO_DETECT_DOCK  904  the berth was not seen where the database says it is
                           within ``initial_perception_timeout``
FAILED_TO_CONTROL   905    the approach failed ``max_retries + 1`` times, the
                           vessel touched something, or undocking timed out
UNKNOWN             999    anything else (the simulation failed, the time limit)
==================  =====  ====================================================
"""

from __future__ import annotations

NONE = 0
DOCK_NOT_IN_DB = 901
DOCK_NOT_VALID = 902
FAILED_TO_STAGE = 903
FAILED_TO_DETECT_DOCK = 904
FAILED_TO_CONTROL = 905
UNKNOWN = 999

ERROR_NAMES = {
    NONE: "NONE",
    DOCK_NOT_IN_DB: "DOCK_NOT_IN_DB",
    DOCK_NOT_VALID: "DOCK_NOT_VALID",
    FAILED_TO_STAGE: "FAILED_TO_STAGE",
    FAILED_TO_DETECT_DOCK: "FAILED_TO_DETECT_DOCK",
    FAILED_TO_CONTROL: "FAILED_TO_CONTROL",
    UNKNOWN: "UNKNOWN",
}


def error_name(code: int) -> str:
    """The Nav2 name of an error ``code`` (``UNKNOWN`` for a code not listed)."""
    return ERROR_NAMES.get(int(code), "UNKNOWN")


__all__ = ["ERROR_NAMES", "error_name", "NONE", "DOCK_NOT_IN_DB", "DOCK_NOT_VALID",
           "FAILED_TO_STAGE", "FAILED_TO_DETECT_DOCK", "FAILED_TO_CONTROL", "UNKNOWN"]
