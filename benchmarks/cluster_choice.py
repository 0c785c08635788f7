"""Each cluster's controller chosen on seeds that are not held out: a diagnostic over trained runs
made without ``eval.choice`` (the option of a run that makes the same choice, in
``multiswipt.orchestration.run.choice``, and flies it).

    python benchmarks/cluster_choice.py pretrained/large_area
    python benchmarks/cluster_choice.py RUNS/large_area__scale__*/points/*      # a scale batch
    python benchmarks/cluster_choice.py STUDY/cells/large_area/*/s*/*          # a study's cells

For each run (a folder with checkpoints and a ``metrics.json``; ``triage`` is evaluated on its
seeds where the file holds no figures of it, as in a study's cells), every cluster is evaluated
on the selection seeds 0-19 under the run's policy and under ``triage``. A cluster keeps the
policy only where its mean return there is above the rule's (a tie goes to the rule). Clusters
are independent, so the held-out margins of that mixture follow exactly from the run's
per-cluster, per-episode held-out figures: the script prints the margin over ``triage`` as
trained and with the choice (return with its paired 95 % interval, mean battery), on the run's
own evaluation seeds. docs/AGENTS.md ("Each cluster's controller chosen on seeds that are not
held out") gives what it printed. One torch thread.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch

from multiswipt.network import build_network
from multiswipt.orchestration.jobs import make_jobs
from multiswipt.orchestration.run.choice import make_choice
from multiswipt.orchestration.run.evaluation import evaluate_controller, heuristic_factory
from multiswipt.orchestration.run.folder import open_run
from multiswipt.orchestration.run.policies import policy_factory
from multiswipt.orchestration.run.report import t_half_width as interval


def with_choice(scenario):
    """The run's scenario with ``eval.choice`` on, at its default selection seeds (0-19)."""
    ev = scenario.eval
    choice = ev.choice.model_copy(update={"rule": "triage"})
    return scenario.model_copy(update={"eval": ev.model_copy(update={"choice": choice})})


def main(runs: list[str]) -> None:
    torch.set_num_threads(1)
    for run in runs:
        run_dir, scenario = open_run(run)
        scenario = with_choice(scenario)
        network = build_network(scenario)
        jobs = make_jobs(scenario, run_dir, network)
        choice = make_choice(scenario, network, policy_factory(scenario, network, run_dir, jobs))
        selection = np.array([c["margin"] for c in choice["clusters"]])
        keep = np.array([c["flies"] == "policy" for c in choice["clusters"]])
        held = json.loads((Path(run_dir) / "metrics.json").read_text())["eval"]
        # the learned policy in every cluster (a run made with eval.choice holds it apart)
        pol = held.get("policy_alone", held["policy"])["clusters"]
        if "triage" in held["baselines"]:
            tri = held["baselines"]["triage"]["clusters"]
        else:  # a study's cell: its rules were evaluated once for the study, not in the cell
            rule = heuristic_factory("triage", held["seeds"][0])
            tri = evaluate_controller(scenario, network, rule, held["seeds"])["clusters"]
        sizes = np.array([c["n_terminals"] for c in pol])
        d_ret = np.array([c["episode_return"] for c in pol]) - np.array(
            [c["episode_return"] for c in tri]
        )
        d_bat = (
            np.array([c["episode_mean_energy_uj"] for c in pol])
            - np.array([c["episode_mean_energy_uj"] for c in tri])
        ) * sizes[:, None]
        trained, chosen = d_ret.sum(axis=0), (d_ret * keep[:, None]).sum(axis=0)
        bat_trained = d_bat.sum(axis=0).mean() / sizes.sum()
        bat_chosen = (d_bat * keep[:, None]).sum(axis=0).mean() / sizes.sum()
        print(
            f"{Path(run_dir).name}: layout {scenario.layout.seed}, seed {scenario.train.seed}, "
            f"cluster sizes {sizes.tolist()}; selection margins "
            f"{np.round(selection, 1).tolist()}, policy in "
            f"{keep.astype(int).tolist()}; over triage on {len(trained)} held-out seeds: "
            "as trained "
            f"{trained.mean():+.1f} +- {interval(trained):.1f} / {bat_trained:+.2f} uJ, chosen "
            f"{chosen.mean():+.1f} +- {interval(chosen):.1f} / {bat_chosen:+.2f} uJ"
        )


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: python benchmarks/cluster_choice.py RUN_DIR [RUN_DIR ...]")
    main(sys.argv[1:])
