#!/usr/bin/env bash
# The main job: set up whatever is missing, then walk the committed design bundle in the
# MuJoCo sim node with the policy node, over ROS 2 (separate processes), and report.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
exec wow-orin-demo "$@"
