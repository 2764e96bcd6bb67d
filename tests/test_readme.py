"""The README's worked examples run as written."""

import re
import shlex
from pathlib import Path

from wingman.validation.cli import main

README = (Path(__file__).parents[1] / "README.md").read_text()


def blocks() -> list[str]:
    return re.findall(r"```(?:python)?\n(.*?)```", README, flags=re.S)


def test_the_law_example_runs_as_written(tmp_path, monkeypatch, capsys):
    files = {m.group(1): b for b in blocks() if (m := re.match(r"# file: (\S+)\n", b))}
    assert "damped.py" in files
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    command = next(b for b in blocks() if "controller.law=damped:factory" in b)
    argv = shlex.split(command.replace("\\\n", " "))
    assert argv[0] == "PYTHONPATH=." and argv[1].endswith("wingman")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert main(argv[2:]) == 0, capsys.readouterr().err
    assert '"status": "ok"' in capsys.readouterr().out


def test_the_notebook_example_runs_as_written(tmp_path, monkeypatch, capsys):
    code = next(b for b in blocks() if b.startswith("# notebook example"))
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README notebook example", "exec"), {})
    assert (tmp_path / "errors.png").stat().st_size > 1000
    assert capsys.readouterr().out.split()[:2] == ["converging", "converging"]
