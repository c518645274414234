#!/usr/bin/env bash
# The queue of long runs, one at a time (2 cores: never two at once), resumable across sessions:
#   nohup bash results/long_runs.sh >> results/long_runs.log 2>&1 &
# Each step is skipped once its output exists and resumes from its checkpoint otherwise, so the
# same line continues the queue wherever the last session stopped. Order: the deployment
# teacher and its student (results/deploy), then the science issue's independent check
# (results/validation) and reruns (results/rerun). Stop it with `kill -- -PID` or Ctrl-C: each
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

# 1. The deployment teacher (results/deploy/COMMAND): locomotion_deploy's sharp tracking kernel,
#    warm-started from the wide-kernel run's weights, then its student: distilled (warm-started
#    from the committed bundle's gait), head fine-tuned, evaluated per command class (300
#    episodes per class, with and without pushes).
T=results/deploy/teacher
if [ ! -f "$T/train.json" ]; then
  resume=(); [ -f "$T/checkpoint.pt" ] && resume=(--resume)
  run serl train --task locomotion_deploy --preset cpu --seed 0 --thigh 0.33 --shin 0.34 --draws per_robot \
    --iterations 2800 --eval-every 40 --eval-episodes 128 --eval-episode-s 10 \
    --warm-start results/deploy/teacher_wide_kernel/checkpoint_resume.pt --out "$T" "${resume[@]}" \
    >> "$T/train.log" 2>&1  # tracked: the log goes on across sessions and clones
fi
# distill saves only at its end, so its 1000 iterations run as ten stages of 100 (each continues
# the last stage's student with --init-from): a session's end loses one stage (about 8 min) at most.
prev=(--warm-start results/locomotion/seed0/distill/student.pt)
for n in 100 200 300 400 500 600 700 800 900 1000; do
  out=$T/distill_stages/$n; [ "$n" = 1000 ] && out=$T/distill_warm
  if [ ! -f "$out/student.pt" ]; then
    run serl distill --run "$T" --iterations 100 "${prev[@]}" --out "$out" >> results/deploy/distill.log 2>&1
  fi
  prev=(--init-from "$out/student.pt")
done
if [ ! -f "$T/distill/student.pt" ]; then
  run serl finetune --run "$T" --init-from "$T/distill_warm/student.pt" --iterations 500 --learning-rate 3e-4 \
    --out "$T/distill" > results/deploy/finetune.log 2>&1
fi
if [ ! -f "$T/distill/per_command.json" ]; then
  run serl evaluate --run "$T" --student "$T/distill" --episodes 300 > results/deploy/evaluate_student.log 2>&1
fi

# 2. The independent check of the shared teachers' landscape: 6 designs x 2 seeds, scored by the
#    sweep's own fitness rollout (docs/serl.md, the verdict rule).
if [ ! -f results/validation/validation.json ]; then
  run serl validate --out results/validation --teachers results/locomotion/seed0 results/locomotion/seed1 \
    results/locomotion/seed2 --seeds 0,1 >> results/validation/validate.log 2>&1
fi

# 3. Uncensored speed: SERL max_velocity, 3 seeds (one job at a time), then the five comparison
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
