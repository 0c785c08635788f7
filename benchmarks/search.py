"""A trained rule-free pointer fleet alone and with decision-time search (``multiswipt.search``),
beside `triage` and `rollout`, on the same seeds, with the wall time per episode of each.

    python benchmarks/search.py RUN_DIR                       # validation seeds 20000-20009
    python benchmarks/search.py RUN_DIR --episodes 20 --samples 16 --z 2
    python benchmarks/search.py RUN_DIR --split test          # a fixed configuration's figures
    python benchmarks/search.py --rows OUT.json ...           # docs/AGENTS.md's rows from outputs
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from multiswipt.network import build_network
from multiswipt.orchestration.jobs import make_jobs
from multiswipt.orchestration.run.evaluate import evaluation_seeds, with_evaluation
from multiswipt.orchestration.run.evaluation import evaluate_controller, heuristic_factory
from multiswipt.orchestration.run.folder import open_run
from multiswipt.orchestration.run.policies import policy_factory
from multiswipt.search import search_factory

ALONE, SEARCHED = "policy", "policy + search (samples arrivals)"


def over(x: dict, tri: dict) -> str:
    """Return and mean battery over `triage`'s, in per cent."""
    r, b = x["return"] / tri["return"] - 1, x["mean_energy_uj"] / tri["mean_energy_uj"] - 1
    return f"{100 * r:+.2f} % / {100 * b:+.2f} %"


def rows(paths: list[Path]) -> None:
    """A markdown row per output of this script: the policy alone and with search, each over
    `triage`, and the search's share of the `triage` -> `rollout` gap on return."""
    print(
        "| run | seeds | samples | policy alone: return / battery over `triage` | + search | "
        "gap | s per episode (alone / + search) |"
    )
    print("|---|---|---|---|---|---|---|")
    for path in paths:
        d = json.loads(path.read_text())
        tri, rol = d["triage"], d["rollout (samples arrivals)"]

        gap = 100 * (d[SEARCHED]["return"] - tri["return"]) / (rol["return"] - tri["return"])
        print(
            f"| {path.stem} | {d['seeds'][0]}-{d['seeds'][1]} | {d['samples']} | "
            f"{over(d[ALONE], tri)} | {over(d[SEARCHED], tri)} | {gap:+.0f} % | "
            f"{d[ALONE]['s_per_episode']:.2f} / {d[SEARCHED]['s_per_episode']:.1f} |"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path, nargs="?")
    ap.add_argument("--rows", type=Path, nargs="+", help="print the rows of these outputs")
    ap.add_argument("--split", default="validation", help="test | validation (default)")
    ap.add_argument("--episodes", type=int, default=10, help="the split's first seeds")
    ap.add_argument("--samples", type=int, default=16, help="futures per choice and UAV")
    ap.add_argument("--z", type=float, default=2.0, help="the gain's threshold, standard errors")
    args = ap.parse_args()
    if args.rows:
        return rows(args.rows)
    run_dir, scenario = open_run(args.run_dir)
    scenario = with_evaluation(scenario, None, None, args.split)
    network = build_network(scenario)
    seeds = evaluation_seeds(scenario.eval, args.episodes)
    learned = policy_factory(scenario, network, run_dir, make_jobs(scenario, run_dir, network))
    controllers = {
        ALONE: learned,
        SEARCHED: search_factory(learned, args.samples, args.z),
        "triage": heuristic_factory("triage", seeds[0]),
        "rollout (samples arrivals)": heuristic_factory("rollout", seeds[0]),
    }
    out = {"run": str(run_dir), "seeds": [seeds[0], seeds[-1]], "samples": args.samples}
    for name, factory in controllers.items():
        start = time.perf_counter()
        fleet = evaluate_controller(scenario, network, factory, seeds)["fleet"]
        out[name] = {
            "return": round(fleet["return"], 1),
            "mean_energy_uj": round(fleet["mean_energy_uj"], 2),
            "s_per_episode": round((time.perf_counter() - start) / len(seeds), 3),
        }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
