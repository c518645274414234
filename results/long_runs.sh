#!/usr/bin/env bash
# The queue of long runs, one at a time (2 cores: never two at once), resumable across sessions:
#   nohup bash results/long_runs.sh >> results/long_runs.log 2>&1 &
# Each step is skipped once its output exists and resumes from its checkpoint otherwise, so the
# same line continues the queue wherever the last session stopped. Order: the science issue's
# independent check (results/validation) and reruns (results/rerun); the deployment teacher's
# restart (below) goes first once it exists. Stop it with `kill -- -PID` or Ctrl-C: each
# serl command saves what it has and exits 130.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
# shellcheck disable=SC1091
source scripts/env.sh >/dev/null
run() { echo "== $(date -u +%FT%TZ) $*"; nice -n 5 "$@"; }
mkdir -p results/validation results/rerun/comparison
# A clone has no checkpoint.pt (never tracked): an unfinished run's committed copy,
# checkpoint_resume.pt, is where it resumes (results/snapshot.sh writes it at a session's end).
find results -name checkpoint_resume.pt | while read -r ck; do
  d=$(dirname "$ck")
  [ -f "$d/teacher.pt" ] || [ -f "$d/checkpoint.pt" ] || cp "$ck" "$d/checkpoint.pt"
done

# 1. The independent check of the shared teachers' landscape: 6 designs x 2 seeds, scored by the
#    sweep's own fitness rollout (docs/serl.md, the verdict rule).
if [ ! -f results/validation/validation.json ]; then
  run serl validate --out results/validation --teachers results/locomotion/seed0 results/locomotion/seed1 \
    results/locomotion/seed2 --seeds 0,1 >> results/validation/validate.log 2>&1
fi

# 2. Uncensored speed: SERL max_velocity, 3 seeds (one job at a time), then the five comparison
#    runs that the raised clip and the per-robot gait period change.
run serl replicate --task max_velocity --preset cpu --seeds 0,1,2 --out results/rerun/max_velocity \
  --cpus-per-job 2 >> results/rerun/max_velocity.log 2>&1
for job in cassie:locomotion cassie:max_velocity h1:locomotion h1:max_velocity wow_orin:max_velocity; do
  robot=${job%%:*} task=${job##*:} out=results/rerun/comparison/${robot}_${task}
  design=(); [ "$robot" = wow_orin ] && design=(--thigh 0.33 --shin 0.34)
  if [ ! -f "$out/train.json" ]; then
    resume=(); [ -f "$out/checkpoint.pt" ] && resume=(--resume)
    mkdir -p "$out"
    run serl train --robot "$robot" --task "$task" "${design[@]}" --preset cpu --seed 0 --out "$out" "${resume[@]}" \
      >> "$out/train.log" 2>&1
  fi
  [ -f "$out/metrics.json" ] || run serl evaluate --run "$out" > "$out/evaluate.log" 2>&1
done
echo "== $(date -u +%FT%TZ) the queue is done"

# The deployment teacher waits for its restart: its learning curve met the rule in
# results/README.md at chunk 120 (sideways tracking error still 0.20 m/s for a 0.2 m/s command),
# so it goes on from checkpoint_resume.pt's weights with the sharper tracking kernel, as a run
# of its own. Its steps (teacher, distill, finetune, per-command evaluation) come back first in
# this queue with that restart; until then the queue runs the science issue's runs.
