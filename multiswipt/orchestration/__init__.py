"""The orchestrator, in layers that import only downwards (``tests/test_layers.py``)::

experiments  (scale; study, its cells and report)
    -> run   (a run: runner, training, seed batch, policies, evaluation, folder, log, plots)
        -> errors, stop, jobs, backends   (the bottom: errors, the stop flag, jobs, ``map``)
"""
