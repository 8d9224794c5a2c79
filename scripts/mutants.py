"""Plant small, realistic bugs one at a time in a copy of the tree and run the tests against each: how many of them the suite catches.

Each mutant changes one expression of the package (a bound, a sign, a check, a fallback) the way a
careless edit would. The tests run on a copy (the working tree is never touched), the fast subset
by default (``-m "not slow"``, stopping at the first failure), ``--all`` for the whole suite. A
mutant that survives names a behaviour no test pins down.

    python scripts/mutants.py            # every mutant, about 10-20 minutes here
    python scripts/mutants.py --only 3 7
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IGNORED = shutil.ignore_patterns(".git", ".venv", "logs", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis")


@dataclass(frozen=True)
class Mutant:
    path: str
    before: str
    after: str
    what: str


MUTANTS = (
    Mutant("selfrescue_mj/core/saved.py", "write_atomic(path, lambda f: np.savez(f, **data))",
           "open(path, 'wb').write(b'') or np.savez(path, **data)", "a saved learner (QLearner.save) written in place, not through a temporary file"),
    Mutant("selfrescue_mj/core/files.py", '    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")',
           "    tmp = path", "write_atomic writes in place (config, metrics, episodes)"),
    Mutant("selfrescue_mj/training/evaluation.py", '"success_rate": float(np.mean([e["escaped"] for e in episodes])),',
           '"success_rate": sum(e["escaped"] for e in episodes) / (len(episodes) + 1),', "success_rate over starts + 1"),
    Mutant("selfrescue_mj/viz/rerun_log/scene.py", "quaternion=xyzw(model.geom_quat[g])", "quaternion=model.geom_quat[g]",
           "static geom quaternions passed as wxyz"),
    Mutant("selfrescue_mj/envs/wrappers.py", "return np.clip(np.array((x, v), dtype=np.float32), PAPER_LOW, PAPER_HIGH)",
           "return np.array((x, v), dtype=np.float32)", "PaperState without its clip"),
    Mutant("selfrescue_mj/core/grid.py", "not 0 <= cell < self.n", "not 0 <= cell <= self.n", "cell_centre accepts cell == n"),
    Mutant("selfrescue_mj/core/rewards.py", "return 2.0 if v >= 0.0 else 1.0", "return 2.0 if v > 0.0 else 1.0", "equation (4) with v > 0 for +2"),
    Mutant("selfrescue_mj/learners/q_learning.py", "target = reward if terminated else reward + self.config.gamma * max(self._rows[next_state])",
           "target = reward + self.config.gamma * max(self._rows[next_state])", "the update bootstraps on termination"),
    Mutant("selfrescue_mj/core/dynamics.py", "    if x_next == X_MIN:\n        v_next = 0.0\n", "", "the left wall is not inelastic"),
    Mutant("selfrescue_mj/core/grid.py", "ties_up = int(np.array(edge, dtype=np.float32).view(np.uint32)) & 1 == 0",
           "ties_up = int(np.array(edge, dtype=np.float32).view(np.uint32)) & 1 == 1", "the grid's float32 ties rounded the wrong way"),
    Mutant("selfrescue_mj/learners/rollout.py", "    while steps < max_steps:", "    while steps <= max_steps:", "a trial one step longer than its cap"),
    Mutant("selfrescue_mj/envs/pit_escape.py", "    if v0 * v0 * bend > terrain.GRAVITY:", "    if v0 * v0 * bend > 100 * terrain.GRAVITY:",
           "starts too fast for the ground accepted"),
    Mutant("selfrescue_mj/training/run_folder.py", "fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)", "fcntl.flock(self._fd, fcntl.LOCK_SH | fcntl.LOCK_NB)",
           "the run folder's lock is shared, not exclusive"),
    Mutant("selfrescue_mj/experiments/sweeps/engine.py", "        if repair:\n            os.truncate(path, cut)", "        if False:\n            os.truncate(path, cut)",
           "a torn results row is not cut before appending"),
    Mutant("selfrescue_mj/learners/q_learning.py", "return ties[int(self.rng.integers(len(ties)))]", "return ties[0]", "ties always go to the first action"),
    Mutant("selfrescue_mj/learners/q_learning.py", "if epsilon > 0.0 and self.rng.random() < epsilon:", "if epsilon > 0.0 and self.rng.random() > epsilon:",
           "epsilon-greedy explores with probability 1 - epsilon"),
    Mutant("selfrescue_mj/core/rewards.py", "return ENERGY_SCALE * (mechanical_energy(x_next, v_next) - mechanical_energy(x, v)) / ENERGY_GAP",
           "return ENERGY_SCALE * (mechanical_energy(x, v) - mechanical_energy(x_next, v_next)) / ENERGY_GAP", "energy shaping with its sign flipped"),
    Mutant("selfrescue_mj/viz/rerun_log/logger.py", "        self.next_step = sum(row[\"steps\"] + 1 for row in done)", "        self.next_step = 0",
           "a resumed --rerun restarts the timeline at step 0"),
    Mutant("selfrescue_mj/viz/replay.py", "    if os.path.lexists(path) and not force:", "    if False:", "replay --save overwrites an existing file"),
    Mutant("selfrescue_mj/training/run.py", "learner, meta = runs.load_table(out, config, fall_back=True)", "learner, meta = runs.load_table(out, config)",
           "resume does not fall back to the previous checkpoint"),
    Mutant("selfrescue_mj/core/terrain.py", "    return slope(x) if x < X_CREST else 0.0", "    return slope(x)", "the plateau past the crest has the valley's slope"),
    Mutant("selfrescue_mj/envs/actions.py", "if isinstance(action, (bool, np.bool_)) or not isinstance(", "if not isinstance(", "a bool is taken as an action"),
    Mutant("selfrescue_mj/training/compiled.py", "            terminated = x_next >= X_GOAL", "            terminated = x_next > X_GOAL", "the compiled learner's goal test is strict"),
    Mutant("selfrescue_mj/experiments/sweeps/spec.py", '"stop_at_first_escape": self.stop_at_first_escape, "starts": self.starts}',
           '"stop_at_first_escape": self.stop_at_first_escape}', "a sweep task's key ignores its evaluation"),
    Mutant("selfrescue_mj/training/config.py", '_whole("episodes", self.episodes, 1, MAX_EPISODES)', '_whole("episodes", self.episodes, 0, MAX_EPISODES)',
           "zero episodes accepted"),
)


def plant(mutant: Mutant, tree: Path) -> None:
    path = tree / mutant.path
    text = path.read_text()
    if text.count(mutant.before) != 1:
        raise SystemExit(f"mutant '{mutant.what}': its expression is in {mutant.path} {text.count(mutant.before)} times, not once; update it")
    path.write_text(text.replace(mutant.before, mutant.after))


def survives(mutant: Mutant, everything: bool) -> tuple[bool, float, str]:
    """Whether the tests pass with ``mutant`` planted (a survivor), how long they took, and the first failure."""
    with tempfile.TemporaryDirectory(prefix="mutant-") as tmp:
        tree = Path(tmp) / "tree"
        shutil.copytree(ROOT, tree, ignore=IGNORED)
        plant(mutant, tree)
        cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *([] if everything else ["-m", "not slow"])]
        t0 = time.perf_counter()
        # The copy comes first on the path, so its package is the one imported (the checkout's
        # editable install only adds a fallback finder).
        proc = subprocess.run(cmd, cwd=tree, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(tree)})
        failed = next((line for line in proc.stdout.splitlines() if line.startswith("FAILED")), "")
        return proc.returncode == 0, time.perf_counter() - t0, failed


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--only", type=int, nargs="+", default=None, metavar="K", help="run only these mutants (1-based, as listed)")
    p.add_argument("--all", action="store_true", help="the whole suite, not only its fast subset")
    p.add_argument("--list", action="store_true", help="list the mutants and stop")
    args = p.parse_args()
    chosen = [(i, m) for i, m in enumerate(MUTANTS, 1) if args.only is None or i in args.only]
    if args.list:
        for i, m in chosen:
            print(f"{i:>3}  {m.path}: {m.what}")
        return 0
    survivors = []
    for i, mutant in chosen:
        alive, seconds, failed = survives(mutant, args.all)
        print(f"{i:>3}  {'SURVIVED' if alive else 'caught  '}  {seconds:6.1f} s  {mutant.what}" + (f"  ({failed[7:]})" if failed else ""), flush=True)
        if alive:
            survivors.append(mutant)
    print(f"\nthe tests caught {len(chosen) - len(survivors)} of {len(chosen)} mutants")
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
