"""Two versions of the grains solver in one process, stepped in turn from the same state: the
ratio of their CPU time a step with the machine's noise shared between them.

    python benchmarks/grains_ab.py OLD_CHECKOUT NEW_CHECKOUT [--grains 11001] [--threads 1]
        [--rounds 6] [--steps 8]

The old checkout's ``src/chahan`` is copied under a name of its own (``chahan_ab0``: its
``chahan`` imports renamed) into a scratch folder (kept, so numba's cache there spares the
next run the minutes of compiling) and imported from there; the new one is imported as
``chahan`` from its ``src``. The state is a
portion filled into the frying pan, settled 0.3 s and sloshed 10 steps by the old version;
each round loads it into both solvers (``load_state_arrays``) and times ``--steps`` steps of
the sloshing pan (``bench_grains``'s: 15 deg at 1 Hz) on each, alternating which goes first,
and the state carries on from the old version's end. Prints the medians, the ratio new/old,
and whether both ended every round bitwise the same.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import math
import os
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REST = (0.0, 0.15, 0.0)


def package_copy(checkout: Path, name: str, scratch: Path) -> None:
    src = checkout / "src" / "chahan"
    stamp = hashlib.sha256(b"".join(f.read_bytes() for f in sorted(src.rglob("*.py")))).hexdigest()
    target = scratch / name
    if (target / "STAMP").is_file() and (target / "STAMP").read_text() == stamp:
        return
    shutil.rmtree(target, ignore_errors=True)
    shutil.copytree(src, target, ignore=shutil.ignore_patterns("__pycache__"))
    for f in target.rglob("*.py"):
        text = f.read_text()
        text = re.sub(r"\b(from|import) chahan\b", rf"\1 {name}", text)
        text = re.sub(r"\bchahan\.(?=[a-z_]+)", f"{name}.", text)
        f.write_text(text)
    (target / "STAMP").write_text(stamp)


def slosh(k: int, dt: float) -> np.ndarray:
    a = -math.radians(15.0) * math.sin(2 * math.pi * k * dt)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def checkout_args(doc: str) -> argparse.ArgumentParser:
    """The arguments both A/B benchmarks take: the two checkouts, the portion, threads, scratch."""
    ap = argparse.ArgumentParser(description=doc.split("\n")[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--grains", type=int, default=11001)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--scratch", type=Path, default=Path(tempfile.gettempdir()) / "grains_ab")
    return ap


def versions(args) -> tuple[str, str]:
    """Import both: the old version as a renamed copy; the new one as ``chahan`` from its
    checkout's src (so it shares numba's cache with that checkout's tests and benchmarks).
    Returns their package names, old first."""
    args.scratch.mkdir(parents=True, exist_ok=True)
    sys.path.insert(0, str(args.scratch))
    package_copy(args.old.resolve(), "chahan_ab0", args.scratch)
    sys.path.insert(0, str(args.new.resolve() / "src"))
    import numba
    numba.set_num_threads(args.threads)
    return "chahan_ab0", "chahan"


def solver_of(name: str, args):
    solver_mod = importlib.import_module(f"{name}.grains.solver")
    config_mod = importlib.import_module(f"{name}.config")
    params = solver_mod.GrainParams.from_config(config_mod.load_config(), grain_count=args.grains)
    return solver_mod.GrainSolver(params, position=REST, threads=args.threads)


def sloshed(old, new) -> dict:
    """The start state: a portion filled into the pan, settled 0.3 s and sloshed 10 steps by
    ``old``, loaded into ``new``; returns it."""
    old.fill_pan(0)
    old.settle(0.3)
    for k in range(10):
        old.step(slosh(k, old.params.dt), REST)
    state = old.state_arrays()
    new.load_state_arrays(state)
    return state


def main() -> None:
    ap = checkout_args(__doc__)
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--steps", type=int, default=8)
    args = ap.parse_args()
    solvers = [solver_of(name, args) for name in versions(args)]
    state = sloshed(*solvers)
    dt = solvers[0].params.dt
    for k in range(2):  # warm both (compiled, caches)
        for s in solvers:
            s.load_state_arrays(state)
            s.step(slosh(k, dt), REST)
    times = [[], []]
    same = True
    k0 = 10
    for r in range(args.rounds):
        ends = [None, None]
        for which in ((0, 1) if r % 2 == 0 else (1, 0)):
            s = solvers[which]
            s.load_state_arrays(state)
            c = time.process_time()
            for k in range(args.steps):
                s.step(slosh(k0 + k, dt), REST)
            times[which].append((time.process_time() - c) / args.steps * 1e3)
            ends[which] = s.state_arrays()
        same &= all(np.array_equal(ends[0][n], ends[1][n], equal_nan=True) for n in ends[0])
        state = ends[0]
        k0 += args.steps
    a, b = statistics.median(times[0]), statistics.median(times[1])
    print(f"load average {os.getloadavg()[0]:.2f}; {args.grains} grains, {args.threads} thread(s), "
          f"{args.rounds} rounds of {args.steps} steps; CPU a step, median: old {a:.2f} ms, new {b:.2f} ms, "
          f"new/old {b / a:.3f}; bitwise the same every round: {same}")
    print("  old:", " ".join(f"{t:.1f}" for t in times[0]))
    print("  new:", " ".join(f"{t:.1f}" for t in times[1]))


if __name__ == "__main__":
    main()
