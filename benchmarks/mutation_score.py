"""The mutation score of core/ and control/ as a whole, estimated from a uniform sample of mutants.

    python3 benchmarks/mutation_score.py --sample 240 --seed 0 --before cb2b390 --jobs 2 \
        --out results/mutation_score.jsonl

Every module under primlafd_ros/core/ and primlafd_ros/control/ is enumerated with cosmic-ray (the
registry's 8.9) and the same one-replacement-per-operator filter as benchmarks/mutation.sh; a
uniform random sample of all those mutants (seeded) is drawn, and each one is applied in a scratch
worktree of HEAD and of the --before commit and judged by the quick tier (`-m "not slow"`): killed
when any selected test fails. The tests selected for a mutant are the quick test files whose tests
executed the mutated lines at that commit (a coverage run of the quick tier with pytest-cov's
context per test), or, where no test executed them in-process, every quick test file that names the module.
A line run only in a subprocess, or only at import, is judged by the second rule.

A mutant that does not apply at --before (its code changed since) is "n/a" there: the paired
counts are over the code both commits share. For the score of an older commit's own code, draw
its own sample: --commit OLD without --before. Rows are appended
to --out as they finish (a rerun skips the mutants already in it), and the score of each commit is
printed with its 95 % Wilson interval, and the paired counts (killed at one commit and not the other)."""
from __future__ import annotations

import argparse
import concurrent.futures as futures
import glob
import json
import math
import os
import random
import re
import signal
import sqlite3
import subprocess
import sys
import tempfile
import threading

#: one replacement per operator (as mutmut's set: a binary operator to its inverse, a comparison to
#: its boundary and its opposite, numbers, not/and/or, booleans); benchmarks/mutation.sh uses it too
KEEP = re.compile(r"core/(NumberReplacer|AddNot|ReplaceOrWithAnd|ReplaceAndWithOr|ReplaceTrueWithFalse|ReplaceFalseWithTrue|"
                  r"ReplaceBreakWithContinue|ReplaceContinueWithBreak|ZeroIterationForLoop|RemoveDecorator|"
                  r"ReplaceUnaryOperator_.*_Delete|ReplaceBinaryOperator_(Add_Sub|Sub_Add|Mul_Div|Div_Mul|Pow_Mul|FloorDiv_Div|Mod_Mul)|"
                  r"ReplaceComparisonOperator_(Gt_GtE|GtE_Gt|Lt_LtE|LtE_Lt|Gt_Lt|Lt_Gt|GtE_LtE|LtE_GtE|Eq_NotEq|NotEq_Eq|"
                  r"Is_IsNot|IsNot_Is|In_NotIn|NotIn_In))$")
PACKAGE_GLOBS = ("primlafd_ros/core/**/*.py", "primlafd_ros/control/*.py")


def sh(*cmd, cwd=None, check=True, **kw):
    return subprocess.run(cmd, cwd=cwd, check=check, capture_output=True, text=True, **kw)


def modules(tree: str) -> list[str]:
    found = []
    for pattern in PACKAGE_GLOBS:
        for path in sorted(glob.glob(os.path.join(tree, pattern), recursive=True)):
            if os.path.getsize(path) > 200:              # the package __init__ files hold no code
                found.append(os.path.relpath(path, tree))
    return found


def enumerate_mutants(work: str, tree: str, cosmic: str) -> list[dict]:
    """Every kept (module, operator, occurrence) of HEAD, from one cosmic-ray init per module."""
    out = []
    for module in modules(tree):
        toml = os.path.join(work, "enum.toml")
        with open(toml, "w") as f:
            f.write(f'[cosmic-ray]\nmodule-path = "{module}"\ntimeout = 60.0\nexcluded-modules = []\n'
                    f'test-command = "true"\n[cosmic-ray.distributor]\nname = "local"\n')
        db = os.path.join(work, "enum.sqlite")
        if os.path.exists(db):
            os.remove(db)
        sh(f"{cosmic}/cosmic-ray", "init", toml, db, cwd=tree)
        rows = sqlite3.connect(db).execute(
            "select module_path, operator_name, occurrence, start_pos_row from mutation_specs").fetchall()
        out += [dict(module=module, operator=op, occurrence=occ, line=row) for _, op, occ, row in rows if KEEP.match(op)]
    return out


def worktree(root: str, commit: str) -> str:
    wt = tempfile.mkdtemp(prefix="primlafd_mutscore_")
    sh("git", "-C", root, "worktree", "add", "-f", "--detach", wt, commit)
    sh(f"{root}/.venv/bin/python", "setup.py", "-q", "build_ext", "--inplace", cwd=wt)   # this commit's C laws
    return wt


def coverage_map(root: str, wt: str, covlib: str) -> dict:
    """(module path, line) -> the quick test files whose tests ran that line in-process."""
    rc = os.path.join(wt, ".mutscore_coveragerc")
    with open(rc, "w") as f:
        f.write(f"[run]\nsource = {wt}/primlafd_ros\ndata_file = {wt}/.mutscore_coverage\n")
    env = {**os.environ, "PYTHONPATH": f"{wt}:{covlib}", "OMP_NUM_THREADS": "1"}
    # pytest-cov's per-test contexts name the test's node id ("test/test_x.py::test_y|run")
    subprocess.run([f"{root}/.venv/bin/python", "-m", "pytest", "-q", "-m", "not slow", "-p", "no:cacheprovider",
                    "--cov", f"--cov-config={rc}", "--cov-context=test", "--cov-report="], cwd=wt, env=env,
                   capture_output=True, text=True)
    code = (f"import coverage, json, os, sys\nd = coverage.CoverageData(basename=sys.argv[1]); d.read()\n"
            f"out = {{}}\nfor fn in d.measured_files():\n"
            f"    rel = os.path.relpath(fn, sys.argv[2])\n"
            f"    out[rel] = {{str(k): sorted(set(v)) for k, v in d.contexts_by_lineno(fn).items()}}\n"
            f"print(json.dumps(out))\n")
    raw = json.loads(sh(f"{root}/.venv/bin/python", "-c", code, f"{wt}/.mutscore_coverage", wt,
                        env={**env}).stdout)
    cmap = {}
    for rel, lines in raw.items():
        for line, contexts in lines.items():
            files = {c.split("::")[0] for c in contexts if "::" in c}
            files = {f for f in files if os.path.isfile(os.path.join(wt, f))}
            if files:
                cmap[(rel, int(line))] = files
    return cmap


def quick_files_naming(wt: str, module: str) -> list[str]:
    stem = os.path.splitext(os.path.basename(module))[0]
    return sorted(os.path.relpath(p, wt) for p in glob.glob(f"{wt}/test/test_*.py")
                  if re.search(rf"\b{stem}\b", open(p).read()))


def changed_lines(wt: str) -> list[int]:
    lines = []
    for m in re.finditer(r"^@@ -\d+(?:,\d+)? \+(\d+)(?:,(\d+))? @@", sh("git", "-C", wt, "diff", "-U0").stdout, re.M):
        start, count = int(m.group(1)), int(m.group(2) or 1)
        lines += list(range(start, start + max(count, 1)))
    return lines


def judge(root: str, wt: str, patch: str, module: str, cmap: dict) -> dict:
    applied = subprocess.run(["git", "-C", wt, "apply", "--recount", "-p1", "-"], input=patch, text=True,
                             capture_output=True)
    if applied.returncode != 0:
        return dict(outcome="n/a")
    try:
        lines = changed_lines(wt)
        tests = set()
        for line in lines:                       # the statement's first line is what coverage records
            for back in range(0, 6):
                if (module, line - back) in cmap:
                    tests |= cmap[(module, line - back)]
                    break
        rule = "coverage" if tests else "names the module"
        tests = sorted(tests) or quick_files_naming(wt, module)
        if not tests:
            return dict(outcome="survived", rule="no test", tests=[])
        try:
            run = subprocess.run([f"{root}/.venv/bin/python", "-m", "pytest", "-q", "-x", "-m", "not slow",
                                  "-p", "no:cacheprovider", *tests], cwd=wt, capture_output=True, text=True,
                                 timeout=600, env={**os.environ, "PYTHONPATH": wt, "OMP_NUM_THREADS": "1"})
            # 1: a test failed, 2: collection failed (an import the mutant broke); 4 or 5 (usage,
            # nothing collected) would be this script's own error, never a kill
            outcome = {0: "survived", 1: "killed", 2: "killed"}.get(run.returncode, f"error {run.returncode}")
        except subprocess.TimeoutExpired:
            outcome = "killed"
        return dict(outcome=outcome, rule=rule, tests=tests)
    finally:
        sh("git", "-C", wt, "checkout", "-q", "--", "primlafd_ros")


def wilson(k: int, n: int) -> tuple[float, float]:
    if n == 0:
        return (float("nan"), float("nan"))
    z, p = 1.96, k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (c - h, c + h)


def report(rows: list[dict], commits: list[str]) -> None:
    for c in commits:
        judged = [r[c]["outcome"] for r in rows if r[c]["outcome"] in ("killed", "survived")]
        k = judged.count("killed")
        lo, hi = wilson(k, len(judged))
        print(f"{c}: {k} of {len(judged)} killed = {k / max(len(judged), 1):.1%} (95 % {lo:.1%}-{hi:.1%}); "
              f"{sum(r[c]['outcome'] == 'n/a' for r in rows)} n/a, "
              f"{sum(r[c]['outcome'].startswith('error') for r in rows)} errors")
    if len(commits) == 2:
        both = [r for r in rows if all(r[c]["outcome"] in ("killed", "survived") for c in commits)]
        a, b = commits
        gained = sum(r[a]["outcome"] == "survived" and r[b]["outcome"] == "killed" for r in both)
        lost = sum(r[a]["outcome"] == "killed" and r[b]["outcome"] == "survived" for r in both)
        print(f"paired over {len(both)}: killed at {b} only {gained}, at {a} only {lost}")
    per = {}
    for r in rows:
        per.setdefault(r["module"], []).append(r[commits[-1]]["outcome"])
    print("survivors at", commits[-1], "by module:",
          ", ".join(f"{m.split('primlafd_ros/')[-1]} {o.count('survived')}/{len(o)}" for m, o in sorted(per.items())))


def main() -> int:
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))     # stopped: the worktrees still go (finally)
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sample", type=int, default=240)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--commit", default="HEAD", help="the commit whose mutants are drawn and judged (its code and tests)")
    ap.add_argument("--before", default=None, help="a commit to judge the same mutants at (its tests)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="results/mutation_score.jsonl")
    ap.add_argument("--work", default="/tmp/primlafd_mutscore")
    ap.add_argument("--report-only", action="store_true")
    a = ap.parse_args()
    root = sh("git", "rev-parse", "--show-toplevel").stdout.strip()
    head = sh("git", "-C", root, "rev-parse", "--short", a.commit).stdout.strip()
    commits = ([sh("git", "-C", root, "rev-parse", "--short", a.before).stdout.strip()] if a.before else []) + [head]
    done = [json.loads(line) for line in open(a.out)] if os.path.exists(a.out) else []
    if a.report_only:
        report(done, [c for c in done[0] if re.fullmatch(r"[0-9a-f]{7,}", c)] if done else commits)
        return 0
    os.makedirs(a.work, exist_ok=True)
    cosmic = os.path.join(a.work, "venv", "bin")
    if not os.path.exists(f"{cosmic}/cosmic-ray"):
        sh(sys.executable, "-m", "venv", os.path.join(a.work, "venv"))
        sh(f"{cosmic}/pip", "install", "-q", "cosmic-ray==8.9.0")
    covlib = os.path.join(a.work, "covlib")
    if not os.path.isdir(covlib):
        sh(f"{root}/.venv/bin/python", "-m", "pip", "install", "-q", "--target", covlib, "coverage==7.18.0",
           "pytest-cov==7.1.0")
    trees = {c: [worktree(root, c) for _ in range(a.jobs)] for c in commits}
    try:
        mutants = enumerate_mutants(a.work, trees[head][0], cosmic)
        sample = random.Random(a.seed).sample(mutants, min(a.sample, len(mutants)))
        print(f"{len(mutants)} mutants in {len(modules(trees[head][0]))} modules; sample {len(sample)} (seed {a.seed})",
              flush=True)
        key = lambda m: (m["module"], m["operator"], m["occurrence"])
        seen = {key(r) for r in done}
        todo = [m for m in sample if key(m) not in seen]
        cmaps = {}
        for c in commits:                        # one coverage run per commit, kept in --work for a rerun
            cache = os.path.join(a.work, f"coverage_{c}.json")
            if not os.path.exists(cache):
                with open(cache + ".part", "w") as f:
                    json.dump([[m, line, sorted(t)] for (m, line), t in coverage_map(root, trees[c][0], covlib).items()], f)
                os.replace(cache + ".part", cache)
            cmaps[c] = {(m, line): set(t) for m, line, t in json.load(open(cache))}
            print(f"{c}: {len(cmaps[c])} lines run by quick tests", flush=True)
        free = list(range(a.jobs))
        lock = threading.Lock()

        def one(m):
            with lock:
                slot = free.pop()
            try:
                wt = trees[head][slot]
                sh(f"{cosmic}/cosmic-ray", "apply", m["module"], m["operator"], str(m["occurrence"]), cwd=wt)
                patch = sh("git", "-C", wt, "diff").stdout
                sh("git", "-C", wt, "checkout", "-q", "--", "primlafd_ros")
                row = dict(m, diff=patch)
                for c in commits:
                    row[c] = judge(root, trees[c][slot], patch, m["module"], cmaps[c])
                return row
            finally:
                with lock:
                    free.append(slot)

        with futures.ThreadPoolExecutor(a.jobs) as pool, open(a.out, "a") as out:
            for row in pool.map(one, todo):
                out.write(json.dumps(row) + "\n")
                out.flush()
                done.append(row)
                print(f"{len(done)}/{len(sample)} {row['module'].split('primlafd_ros/')[-1]}:{row['line']} "
                      f"{row['operator'].split('/')[-1]}: " + " ".join(f"{c} {row[c]['outcome']}" for c in commits),
                      flush=True)
        report(done, commits)
    finally:
        for wts in trees.values():
            for wt in wts:
                sh("git", "-C", root, "worktree", "remove", "--force", wt, check=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
