#!/bin/bash
# Mutation testing (issue 48) with cosmic-ray from the registry, in a scratch worktree of HEAD so
# that the checkout and anything running from it are never mutated:
#   bash benchmarks/mutation.sh primlafd_ros/core/control/safety.py test/test_controller.py test/test_safety.py
# prints the session's report: every mutant killed or surviving (the survivors' diffs with -v).
# One replacement per operator is kept (as mutmut's set: a binary operator to its inverse, a
# comparison to its boundary and its opposite, numbers, not/and/or, booleans): mutation_score.KEEP.
# Any failure of the given quick tests kills a mutant (a collection or import error included).
set -euo pipefail
MODULE=$1; shift
ROOT=$(git rev-parse --show-toplevel)
WORK=${MUTATION_WORK:-/tmp/primlafd_mutation}
rm -rf "$WORK" && mkdir -p "$WORK"
git -C "$ROOT" worktree add -f --detach "$WORK/wt" HEAD >/dev/null
trap 'git -C "$ROOT" worktree remove --force "$WORK/wt" >/dev/null 2>&1 || true' EXIT
for so in "$ROOT"/primlafd_ros/*/_*.so; do [ -e "$so" ] && cp "$so" "$WORK/wt/${so#"$ROOT"/}"; done   # the built extensions
python3 -m venv "$WORK/venv" && "$WORK/venv/bin/pip" install -q "cosmic-ray==8.9.0"
cat > "$WORK/runner.sh" <<RUN
#!/bin/bash
cd "$WORK/wt" && PYTHONPATH="$WORK/wt" "$ROOT/.venv/bin/python" -m pytest -q -x -m 'not slow' -p no:cacheprovider $* >/dev/null 2>&1 || exit 1
RUN
chmod +x "$WORK/runner.sh"
cat > "$WORK/session.toml" <<TOML
[cosmic-ray]
module-path = "$MODULE"
timeout = 120.0
excluded-modules = []
test-command = "$WORK/runner.sh"
[cosmic-ray.distributor]
name = "local"
TOML
cd "$WORK/wt"
"$WORK/venv/bin/cosmic-ray" init "$WORK/session.toml" "$WORK/session.sqlite"
"$WORK/venv/bin/python" - "$WORK/session.sqlite" "$ROOT/benchmarks" <<'PY'
import sqlite3, sys
sys.path.insert(0, sys.argv[2])
from mutation_score import KEEP          # the one operator filter (mutation_score.py samples with it too)
db = sqlite3.connect(sys.argv[1])
for job, op in db.execute("select job_id, operator_name from mutation_specs").fetchall():
    if not KEEP.match(op):
        db.execute("delete from mutation_specs where job_id=?", (job,))
        db.execute("delete from work_items where job_id=?", (job,))
db.commit()
PY
"$WORK/venv/bin/cosmic-ray" exec "$WORK/session.toml" "$WORK/session.sqlite"
"$WORK/venv/bin/cr-report" "$WORK/session.sqlite" --show-diff --surviving-only | tail -n 200
