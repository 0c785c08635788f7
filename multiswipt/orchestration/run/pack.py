"""A finished run folder, packed to ship: its policies, scenario, figures and plots, and none of
what only training on needs (replay buffers, the trainer's state and random streams).

``multiswipt evaluate PACKED`` and ``multiswipt.load(PACKED)`` read a packed folder like any run
(the safe checkpoint loader included), and ``evaluate`` says whether it reproduces the shipped
``metrics.json``. A packed run cannot be resumed: its buffers are gone.

    python -m multiswipt.orchestration.run.pack RUN_DIR DEST
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path
from typing import Any

from multiswipt.orchestration.errors import UserError
from multiswipt.orchestration.run.folder import latest_dir, open_run, run_status, write_json

#: The run folder's own files a packed run keeps (those it has).
KEPT_FILES = (
    "scenario.yaml",
    "run.json",
    "metrics.json",
    "choice.json",
    "timing.json",
    "partition.csv",
    "clusters.csv",
    "curves.csv",
    "evals.csv",
    "losses.csv",
    "run.log",
)
#: Checkpoint files only training on reads.
TRAINING_ONLY = ("trainer_state.json", "trainer_rng.npz")


def _training_only(path: Path) -> bool:
    return path.name in TRAINING_ONLY or path.name.endswith(".buffer.npz")


def pack_run(run_dir: str | Path, dest: str | Path) -> dict[str, Any]:
    """Copy the finished run ``run_dir`` into the new folder ``dest``, packed; its record."""
    run_dir, _ = open_run(run_dir)
    dest = Path(dest)
    if run_status(run_dir) != "done":
        raise UserError(f"{run_dir}: the run is {run_status(run_dir)}; only a finished run packs")
    if dest.exists():
        raise UserError(f"{dest}: already exists (a packed run goes into a new folder)")
    dest.mkdir(parents=True)
    for name in KEPT_FILES:
        if (run_dir / name).is_file():
            shutil.copy2(run_dir / name, dest / name)
    if (run_dir / "plots").is_dir():
        shutil.copytree(run_dir / "plots", dest / "plots")
    left_out = []
    for job in sorted(p for p in (run_dir / "checkpoints").iterdir() if p.is_dir()):
        if job.name.endswith(".old") or job.name.startswith("."):
            continue
        source = latest_dir(job)
        if source is None:
            continue
        target = dest / "checkpoints" / job.name
        target.mkdir(parents=True)
        for f in sorted(source.iterdir()):
            if f.is_file() and not _training_only(f):
                shutil.copy2(f, target / f.name)
            elif f.is_file():
                left_out.append(f"checkpoints/{job.name}/{f.name}")
    size = sum(f.stat().st_size for f in dest.rglob("*") if f.is_file())
    record = {"packed_from": run_dir.name, "left_out": left_out, "bytes": size}
    write_json(dest / "pack.json", record)
    return record


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: python -m multiswipt.orchestration.run.pack RUN_DIR DEST", file=sys.stderr)
        return 2
    try:
        record = pack_run(args[0], args[1])
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"{args[1]}: {record['bytes'] / 1e6:.1f} MB, left out {len(record['left_out'])} files")
    return 0


if __name__ == "__main__":
    sys.exit(main())
