"""Re-run the survivors of a cosmic-ray session (benchmarks/mutation.sh) against HEAD's tests.

    python3 benchmarks/mutation_recheck.py /tmp/primlafd_mutation/session.sqlite TESTS...

Each surviving mutant's diff is applied in a scratch worktree of HEAD, the given quick tests run
(any failure kills it, as in mutation.sh), and the tree is restored: after new tests, the
survivors left without re-running the mutants that were already killed (tests only added)."""
from __future__ import annotations

import glob
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile


def main(session: str, tests: list[str]) -> int:
    root = subprocess.check_output(["git", "rev-parse", "--show-toplevel"], text=True).strip()
    rows = sqlite3.connect(session).execute(
        "select s.start_pos_row, s.operator_name, r.diff from mutation_specs s join work_results r "
        "on s.job_id = r.job_id where r.test_outcome = 'SURVIVED' order by s.start_pos_row").fetchall()
    wt = tempfile.mkdtemp(prefix="primlafd_recheck_")
    subprocess.run(["git", "-C", root, "worktree", "add", "-f", "--detach", wt, "HEAD"], check=True, capture_output=True)
    try:
        for so in glob.glob(f"{root}/primlafd_ros/*/_*.so"):          # the built extensions, as mutation.sh
            shutil.copy(so, so.replace(root, wt))
        left = 0
        for row, op, diff in rows:
            patch = diff.replace("--- mutation diff ---\n", "").rstrip("\n")
            while patch.endswith("\n "):             # a blank context line past the file's end (difflib's)
                patch = patch[:-2]
            patch += "\n"
            applied = subprocess.run(["git", "-C", wt, "apply", "--recount", "-p1", "-"], input=patch, text=True,
                                     capture_output=True)
            plus = next((line[1:].strip() for line in diff.splitlines() if line.startswith("+") and
                         not line.startswith("+++")), "")
            if applied.returncode != 0:
                print(f"line {row} {op}: no longer applies (the module changed)")
                continue
            run = subprocess.run([f"{root}/.venv/bin/python", "-m", "pytest", "-q", "-x", "-m", "not slow",
                                  "-p", "no:cacheprovider", *tests], cwd=wt, capture_output=True, text=True,
                                 env={**os.environ, "PYTHONPATH": wt})
            subprocess.run(["git", "-C", wt, "checkout", "-q", "--", "primlafd_ros"], check=True)
            survived = run.returncode == 0
            left += survived
            print(f"{'SURVIVES' if survived else 'killed  '} line {row} {op.split('/')[-1]}: {plus[:100]}")
        print(f"{left} of {len(rows)} survivors still survive")
    finally:
        subprocess.run(["git", "-C", root, "worktree", "remove", "--force", wt], capture_output=True)
    return 0


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2:]))
