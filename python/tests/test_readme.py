"""The README's Python section: its example runs as written."""

import os
import re

from conftest import REPO


def python_blocks():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Python\n", 1)
    assert len(section) == 2, "README.md has no '## Python' section"
    body = re.split(r"\n## ", section[1], maxsplit=1)[0]
    return re.findall(r"```python\n(.*?)```", body, flags=re.S)


def test_the_readme_example_runs(tmp_path, capsys):
    blocks = python_blocks()
    assert blocks, "the Python section has no example"
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        for block in blocks:
            exec(compile(block, "README.md", "exec"), {"__name__": "__readme__"})
    finally:
        os.chdir(cwd)
    printed = capsys.readouterr().out
    assert "closes a loop with frame-" in printed
    assert (tmp_path / "route.map").is_file()
