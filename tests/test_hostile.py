"""Hostile input: whatever file, folder or value the CLI is pointed at, it ends in at most three
lines of stderr, no traceback, a documented exit status, in bounded time, writing nothing outside
its output folder, and never running code read from disk.

Most cases call ``multiswipt.cli.main`` in this process (the import cost is paid once); the few
that need a process of their own (signals, a hang) use a subprocess.
"""

from __future__ import annotations

import io
import json
import pickle
import shutil
import time
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch

from multiswipt.cli import main
from tests.conftest import TINY


@dataclass
class Outcome:
    code: int
    out: str
    err: str
    seconds: float


def invoke(*args: object) -> Outcome:
    """``multiswipt ARGS`` in this process, as its console script runs it."""
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as exit_:
            code = int(exit_.code or 0)
    return Outcome(code, out.getvalue(), err.getvalue(), time.perf_counter() - t0)


def check(res: Outcome, code: int, *needles: str, max_s: float = 30.0) -> str:
    """The outcome has exit status ``code``, at most three lines of stderr, no traceback, and
    (for an error) a first line that holds every needle; returns that line."""
    lines = res.err.strip().splitlines()
    assert res.code == code, (res.code, res.err)
    assert "Traceback" not in res.err + res.out
    assert len(lines) <= 3, res.err
    assert res.seconds < max_s, res.seconds
    first = lines[0] if lines else ""
    if code == 2:
        assert first.startswith("error: "), res.err
    for n in needles:
        assert n in first, first
    return first


# -- a small finished run, and copies of it ------------------------------------------------

SMALL = ("--set", "train.steps=10", "--set", "train.eval_interval=0",
         "--set", "train.checkpoint_interval=0", "--set", "eval.episodes=1",
         "--set", "eval.baselines=[random]")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("hostile_scenarios") / "tiny.yaml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def done_run(tiny, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("hostile_runs")
    res = invoke("run", tiny, "--out", out, "--quiet", "--no-plots", *SMALL)
    assert res.code == 0, res.err
    return Path(res.out.strip().splitlines()[-1])


def copy_run(run: Path, where: Path, status: str | None = None) -> Path:
    """A copy of ``run`` in ``where``; ``status`` rewrites its run.json (e.g. to resume it)."""
    dst = where / run.name
    shutil.copytree(run, dst)
    if status is not None:
        info = json.loads((dst / "run.json").read_text())
        info["status"] = status
        (dst / "run.json").write_text(json.dumps(info))
    return dst


# -- 1. loading never executes code --------------------------------------------------------

class _Plant:
    """Pickled, it calls ``exec`` when loaded: the code writes the marker file."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (exec, (f"open({str(self.marker)!r}, 'w').write('ran')",))


def _plants(marker: Path, name: str) -> list[tuple[str, bytes | None]]:
    """Malicious contents for a file called ``name``: a bare pickle, and the format-shaped one."""
    plants: list[tuple[str, bytes | None]] = [("pickle", pickle.dumps(_Plant(marker)))]
    if name.endswith(".pt"):
        buf = io.BytesIO()
        torch.save({"meta": _Plant(marker), "state": {}}, buf)
        plants.append(("torch.save", buf.getvalue()))
    if name.endswith(".npz"):
        buf = io.BytesIO()
        np.savez(buf, obs=np.array([_Plant(marker)], dtype=object))
        plants.append(("npz object array", buf.getvalue()))
    return plants


#: Files each command reads, so a plant there must be refused (exit 2, the file named).
READS = {
    "evaluate": {"scenario.yaml", "policy_map.json", "shared.pt", "shared.pt.buffer.npz"},
    "resume": {"scenario.yaml", "run.json", "policy_map.json", "shared.pt", "shared.pt.buffer.npz",
               "trainer_state.json", "trainer_rng.npz"},
}


def test_planted_pickles_never_run(done_run, tmp_path, capsys) -> None:
    files = sorted(p.relative_to(done_run) for p in done_run.rglob("*") if p.is_file())
    assert Path("checkpoints/fleet/shared.pt") in files and len(files) >= 10
    marker = tmp_path / "marker"
    refused: list[str] = []
    for rel in files:
        for kind, data in _plants(marker, rel.name):
            for command in ("evaluate", "resume"):
                case = tmp_path / f"case_{len(refused)}_{command}"
                case.mkdir()
                run = copy_run(done_run, case, status="interrupted" if command == "resume" else None)
                (run / rel).write_bytes(data)
                args = (["evaluate", run, "--episodes", "1", "--quiet"] if command == "evaluate"
                        else ["run", "--resume", run, "--quiet", "--no-plots"])
                res = invoke(*args)
                assert not marker.exists(), f"{rel} ({kind}) ran code on {command}"
                if rel.name in READS[command]:
                    line = check(res, 2, rel.name)
                    refused.append(f"{command} {rel} ({kind}): {line}")
                else:
                    check(res, 0)
                shutil.rmtree(case)
    # Every file a command reads was planted and refused, in each of its formats.
    assert {r.split()[1].split("/")[-1] for r in refused} == READS["evaluate"] | READS["resume"]
    with capsys.disabled():
        print("\nplanted pickles, each refused with one line and exit 2:")
        for line in refused:
            print("  " + line)


def test_old_pickle_trainer_state_is_refused(done_run, tmp_path) -> None:
    run = copy_run(done_run, tmp_path, status="interrupted")
    ckpt = run / "checkpoints" / "fleet"
    (ckpt / "trainer_state.json").unlink()
    (ckpt / "trainer.pkl").write_bytes(pickle.dumps({"episodes": 1}))
    check(invoke("run", "--resume", run, "--quiet", "--no-plots"), 2, "trainer.pkl",
          "old checkpoint format")
