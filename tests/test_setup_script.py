"""scripts/setup.sh keeps its build log in a mktemp file (private, unpredictable name) and
removes it on exit: no fixed /tmp path another user could plant or read."""

from __future__ import annotations

import re
import subprocess

from conftest import ROOT

SETUP = ROOT / "scripts" / "setup.sh"


def test_setup_log_is_a_mktemp_file_removed_on_exit():
    text = SETUP.read_text()
    assert subprocess.run(["bash", "-n", str(SETUP)]).returncode == 0
    assert not re.findall(r"/tmp/[\w.$-]+", text), "fixed /tmp path in setup.sh"
    assert re.search(r'log="\$\(mktemp "\$\{TMPDIR:-/tmp\}/[\w.]+XXXXXX+"\)"', text)
    assert "trap 'rm -f \"$log\"' EXIT" in text
    assert '>"$log" 2>&1' in text
