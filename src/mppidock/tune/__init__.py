"""mppidock.tune: configuration fields tuned by campaigns (``mppidock tune``; Optuna extra).

Modules: ``space`` (the search-space TOML), ``objective`` (a trial's score and the pruning
bound), ``study`` (``run_study``: the Optuna study, resumable) and ``report`` (trial table,
importance, figure, ``best.toml``). See docs/scaling.md.
"""
