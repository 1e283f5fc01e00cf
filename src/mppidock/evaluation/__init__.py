"""mppidock.evaluation: Monte Carlo evaluation campaigns (``mppidock eval``).

Modules: ``seeds`` (episode seeds), ``families`` (dock-frame start families), ``stats``
(Wilson intervals, group summaries), ``params`` (campaign parameters and planning),
``store`` (campaign.json and the append-only episodes.jsonl), ``pool`` (the executor
interface: in-process and worker processes), ``progress`` (the progress line), ``report``
(episodes.csv, summary.json/.md/.png, failures.txt) and ``campaign`` (``run_campaign``, which
ties them together). See docs/evaluation.md.
"""

# The executors ``mppidock eval --executor`` offers (built by ``executors.build_executor``);
# here so that the command's parser needs no import of the campaign machinery.
EXECUTORS = ("local", "ray")
