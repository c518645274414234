#!/usr/bin/env bash
# The test command: set up whatever is missing, check the types (mypy.ini), then run the whole suite.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
python -m mypy --config-file mypy.ini
# Two workers: most node tests wait on wall time (a sim in real time, DDS discovery), so two
# overlap on 2 cores; conftest.py keeps a file's tests, and files that share a resource, in one.
python -m pytest -q -n "${TEST_WORKERS:-2}" --dist loadgroup "$@"
