"""The orchestrator: from a scenario to a run folder (train, evaluate, report), on a backend.

Modules: ``run`` (the ``run`` pipeline), ``training`` (the loop, checkpoints, signals),
``evaluation`` (fixed-seed evaluation and baselines), ``run_dir`` (folders, atomic writes),
``backends`` (local, Ray), ``policies`` (the bridge to ``agents``), ``scale`` and ``inspect_run``
(``scale`` and ``evaluate`` commands).
"""
