"""multiswipt: multi-UAV SWIPT-MEC simulator and cluster orchestrator."""

__version__ = "0.1.0"
