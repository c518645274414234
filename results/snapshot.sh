#!/usr/bin/env bash
# At a session's end: stop the queue's running serl command (SIGINT: it keeps its last whole
# chunk's checkpoint and history and exits 130), then copy each unfinished run's checkpoint.pt
# (never tracked) to checkpoint_resume.pt, which is committed with that run's history and logs;
# results/long_runs.sh copies it back in a fresh clone.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
pkill -INT -f "serl (train|validate|replicate|evolve|distill|finetune)" || true
while pgrep -f "serl (train|validate|replicate|evolve|distill|finetune)" > /dev/null; do sleep 1; done
find results -name checkpoint.pt | while read -r ck; do
  d=$(dirname "$ck")
  [ -f "$d/teacher.pt" ] || { cp "$ck" "$d/checkpoint_resume.pt"; echo "snapshot: $d/checkpoint_resume.pt"; }
done
