"""Faces of the fleet env for other libraries, each behind its own optional extra.

``multiswipt.integrations.benchmarl``: the fleet as a BenchMARL task (``pip install
'multiswipt[marl]'``). Nothing here is imported by ``import multiswipt``: each module loads its
library only when it is imported itself.
"""
