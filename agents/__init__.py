"""Reinforcement-learning agents over plain arrays and gymnasium spaces (no multiswipt imports)."""
