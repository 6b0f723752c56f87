"""The README's Python quick start runs as written (in a scratch folder, the shared data
path pointed at this machine's)."""
import os
import re
import subprocess
import sys

from conftest import DATA, ROOT, needs_model


@needs_model
def test_readme_python_quick_start(tmp_path):
    text = (ROOT / "README.md").read_text()
    block = re.search(r"\*\*From Python\*\*.*?```python\n(.*?)```", text, re.S)
    assert block, "README: no python block after **From Python**"
    code = block.group(1)
    assert len(code.strip().splitlines()) <= 15
    script = tmp_path / "quickstart.py"
    script.write_text(code.replace("../shared/data", str(DATA)))
    p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, env=dict(os.environ))
    assert p.returncode == 0, p.stderr
    assert "(" in p.stdout and "branches" in p.stdout
    assert (tmp_path / "submission.parquet").read_bytes()[:4] == b"PAR1"
