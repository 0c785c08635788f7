"""Networks: SRU, KAN layer, MLPs (all with an optional ensemble axis) and actor/critic heads."""

from agents.nets.kan import KANLayer, spline_bases
from agents.nets.mlp import MLP, EnsembleLinear
from agents.nets.sru import SRU, SRULayer

__all__ = ["KANLayer", "spline_bases", "MLP", "EnsembleLinear", "SRU", "SRULayer"]
