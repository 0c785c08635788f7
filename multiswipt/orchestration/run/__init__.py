"""A run: from a scenario to a run folder (``runner``: train, evaluate, report) and everything
one run needs: its jobs' training (``training``, ``seed_batch``), the learners (``policies``,
``memory``), evaluation (``evaluation``, ``evaluate``), the folder (``folder``, ``state``,
``log``) and its tables and plots (``tables``, ``report``, ``paper_table``)."""
