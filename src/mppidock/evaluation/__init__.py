"""mppidock.evaluation: Monte Carlo evaluation campaigns (``mppidock eval``).

Modules: ``seeds`` (episode seeds), ``families`` (dock-frame start families), ``stats``
(Wilson intervals, group summaries), ``campaign`` (planning, workers, record, resume),
``report`` (episodes.csv, summary.json/.md/.png, failures.txt). See docs/evaluation.md.
"""
