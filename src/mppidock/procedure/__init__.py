"""mppidock.procedure: a docking procedure a vessel can run (docs/procedure.md).

A dock database (:mod:`~mppidock.procedure.database`), tasks as small state machines
(:mod:`~mppidock.procedure.tasks`: docking with staging, detection, retries and Nav2 error
codes; undocking; station keeping; holding), the controller that can also go to a pose
(:mod:`~mppidock.procedure.controller`), the driver that runs tasks over one docking loop
(:mod:`~mppidock.procedure.driver`), one docking request (:mod:`~mppidock.procedure.request`)
and missions (:mod:`~mppidock.procedure.mission`).
"""
