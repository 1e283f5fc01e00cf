"""Run records: the saved run directory (:mod:`~mppidock.logs.rundir`), the ROS 2-typed MCAP
recording (:mod:`~mppidock.logs.mcap_log`, read back by :mod:`~mppidock.logs.mcap_read`) and
its message definitions (:mod:`~mppidock.logs.ros_msgs`). See ``docs/outputs.md``."""
