"""The orchestrator: from a scenario to a run folder (train, evaluate, report), on a backend.

Modules: the commands ``run``, ``scale``, ``study`` (with ``study_report``) and ``evaluate``;
``training`` (the loop, checkpoints, signals), ``evaluation`` (fixed-seed evaluation, baselines,
the per-cluster table), ``policies`` (the bridge to ``agents``: learners, checkpoints, the
controllers of a run's policy), ``backends`` (local, Ray), ``run_dir`` (folders, atomic writes),
``run_log``, ``tables`` (console tables, the run summary), ``report`` (the plots of a run folder).
"""
