"""Experiments over many runs: scaling over the UAV count (``scale``) and studies of scenarios x
algorithms x seeds (``study``, its cells on disk ``cells``, its report ``report`` and
``bounds``)."""
