#!/usr/bin/env bash
# Idempotent setup: .venv with pinned dependencies, then colcon build into install/.
# Run it (do not source it); afterwards `source scripts/env.sh` gives the working shell.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
if [ ! -x .venv/bin/python ]; then
  python3.11 -m venv .venv 2>/dev/null || python3 -m venv .venv
fi
stamp=.venv/.requirements.sha
want="$(sha256sum requirements.txt | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  .venv/bin/python -m pip install -q --upgrade pip
  # torch in the same command as everything else so the pin is honoured.
  .venv/bin/python -m pip install -q -r requirements.txt
  echo "$want" > "$stamp"
fi
# shellcheck disable=SC1091
source .venv/bin/activate
export COLCON_LOG_LEVEL=warning
# The build log goes to a private, unpredictable file (mktemp: mode 0600, O_EXCL), never a
# fixed /tmp name another user could have planted; it is removed on every exit path.
log="$(mktemp "${TMPDIR:-/tmp}/wow_orin_colcon.XXXXXXXX")"
trap 'rm -f "$log"' EXIT
colcon build --symlink-install --event-handlers console_direct- summary- >"$log" 2>&1 \
  || { cat "$log"; exit 1; }
# User-facing CLIs (names with a dash, and `serl`) go on PATH via install/bin;
# node executables stay in install/<pkg>/lib/<pkg>/ for `ros2 run`.
mkdir -p install/bin
find install/bin -type l -delete
for exe in install/*/lib/*/*-* install/*/lib/*/serl; do
  [ -f "$exe" ] && [ -x "$exe" ] && ln -sf "$root/$exe" "install/bin/$(basename "$exe")"
done
true
