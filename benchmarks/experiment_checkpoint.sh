#!/bin/bash
# A long experiment carried across sittings of the runner, and across machines: what is finished, and the
# histories of the runs under way, packed into the repository, and unpacked to resume.
#   benchmarks/experiment_checkpoint.sh pack   OUT DEST   # OUT: the --out of primlafd experiment
#   benchmarks/experiment_checkpoint.sh unpack DEST OUT   # then rerun the same primlafd experiment
# DEST gets demos.tar.gz (the recorded demonstrations, written once) and runs.tar.gz (every run's
# history, result, evaluation, skill files; the trial bags left out except the first run seed's
# (experiment.json's) LfD evaluation bag eval_01.mcap (its first), which the experiment's search-trace figures read), with
# experiment.json, timing.json and endings.jsonl (benchmarks/experiment_endings.py) beside them. A run unpacked half done resumes from its history.
set -euo pipefail
mode=${1:?pack or unpack}; src=${2:?}; dst=${3:?}
mkdir -p "$dst"; src=$(realpath "$src"); dst=$(realpath "$dst")
case "$mode" in
pack)
  mkdir -p "$dst"
  cp "$src/experiment.json" "$dst/"
  [ -f "$src/timing.json" ] && cp "$src/timing.json" "$dst/"
  [ -f "$src/endings.jsonl" ] && cp "$src/endings.jsonl" "$dst/"
  [ -f "$dst/demos.tar.gz" ] || tar -C "$src" -czf "$dst/demos.tar.gz" demos
  first=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["seeds"][0])' "$src/experiment.json")
  (cd "$src" && { find runs -type f ! -path '*/bags/*'; find runs -path "*/seed$first/lfd/*/bags/eval_01.mcap"; } \
      | sort | tar -czf "$dst/runs.tar.gz.tmp" --mtime='2026-01-01' --owner=0 --group=0 -T -)
  mv "$dst/runs.tar.gz.tmp" "$dst/runs.tar.gz"
  echo "packed $(tar tzf "$dst/runs.tar.gz" | grep -c /result.json) finished runs into $dst" ;;
unpack)
  mkdir -p "$dst"
  cp "$src/experiment.json" "$dst/"
  [ -f "$src/timing.json" ] && cp "$src/timing.json" "$dst/"
  [ -f "$src/endings.jsonl" ] && cp "$src/endings.jsonl" "$dst/"
  tar -C "$dst" -xzf "$src/demos.tar.gz"
  tar -C "$dst" -xzf "$src/runs.tar.gz"
  echo "unpacked into $dst: rerun primlafd experiment with --out $dst to resume" ;;
*) echo "usage: $0 pack OUT DEST | unpack DEST OUT" >&2; exit 2 ;;
esac
