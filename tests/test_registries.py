"""The registries (algorithms, heuristics, backends) and everything that lists their names agree."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from typing import get_args

import pytest

import agents
from agents.config import PROFILES, REGISTRY
from multiswipt import cli, heuristics
from multiswipt.config import HEURISTICS, LEARNERS, AgentConfig, EvalConfig
from multiswipt.orchestration import backends
from multiswipt.orchestration.errors import UserError


def test_the_schema_and_the_cli_list_the_registries() -> None:
    assert LEARNERS == agents.ALGORITHMS == tuple(REGISTRY)
    assert HEURISTICS == heuristics.HEURISTIC_NAMES == tuple(heuristics.HEURISTICS)
    assert not set(LEARNERS) & set(HEURISTICS)
    assert EvalConfig().baselines == list(heuristics.DEFAULT_BASELINES)
    assert set(HEURISTICS) - set(heuristics.DEFAULT_BASELINES) == {"rollout"}
    assert get_args(AgentConfig.model_fields["profile"].annotation) == PROFILES
    assert cli.BACKENDS is backends.BACKENDS
    for name in (*LEARNERS, *HEURISTICS):
        assert name in cli.KEYS_EPILOG


def test_each_entry_is_what_its_name_says() -> None:
    for name, cls in heuristics.HEURISTICS.items():
        assert cls.name == name
    for name, cls in backends.BACKENDS.items():
        assert cls.name == name and isinstance(backends.backend(name), cls)
    for name, spec in REGISTRY.items():
        learner = spec.learner_class()
        assert issubclass(learner, agents.Learner)
        assert set(spec.presets) == set(PROFILES)
        fields = {f.name for f in dataclasses.fields(spec.config)}
        for profile in PROFILES:
            assert set(spec.presets[profile]) <= fields, (name, profile)
            cfg = agents.preset(name, profile)
            assert spec.network is None or cfg.network == spec.network
        # A learner says whether it has a replay buffer; its hyperparameters then size it.
        assert agents.has_buffer(name) == ("buffer_size" in fields) == learner.has_buffer


def test_an_unknown_backend_names_the_registry() -> None:
    with pytest.raises(
        UserError, match="--backend: unknown backend 'slurm' .choose from local, ray."
    ):
        backends.backend("slurm")


def test_reading_the_registries_imports_no_torch() -> None:
    code = (
        "import sys, multiswipt.cli, agents; "
        "print(sorted({'torch', 'networkx', 'numba'} & set(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
