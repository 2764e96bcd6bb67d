"""The README's and the docs' worked examples run as written."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

from wingman.validation.cli import main

ROOT = Path(__file__).parents[1]
PAGES = {
    p.relative_to(ROOT).as_posix(): p.read_text()
    for p in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
}
README = PAGES["README.md"]


def blocks() -> list[str]:
    return [
        b
        for text in PAGES.values()
        for b in re.findall(r"```(?:python)?\n(.*?)```", text, flags=re.S)
    ]


def example_files() -> dict[str, str]:
    return {m.group(1): b for b in blocks() if (m := re.match(r"# file: (\S+)\n", b))}


def test_the_law_example_runs_as_written(tmp_path, monkeypatch, capsys):
    files = example_files()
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


def test_the_plant_example_runs_as_written(tmp_path, monkeypatch, capsys):
    code = next(b for b in blocks() if b.startswith("# plant example"))
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs/api.md plant example", "exec"), {})
    verdict, error_m = capsys.readouterr().out.split()
    assert verdict == "converging" and 0 < float(error_m) < 0.1


def test_the_bounds_helper_example_passes_in_a_users_own_test_suite(tmp_path):
    files = example_files()
    assert "test_damped.py" in files
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_damped.py"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"},
        timeout=300,
    )
    assert done.returncode == 0 and "1 passed" in done.stdout, done.stdout[-1500:]


def quoted_commands() -> list[tuple[str, str]]:
    """Every concrete ``wingman ...`` command of the README and docs: (page, arguments).

    Usage templates (``SCENARIO``, ``[--json]``, ``...``) are left out; so are commands with a
    user's law module or files that only the user has (``mylaw``, ``ci/``), and a subcommand
    named alone in the text.
    """
    found = []
    for page, text in PAGES.items():
        lines = [
            m.group(1).split("  #")[0]
            for b in re.findall(r"```[a-z]*\n(.*?)```", text, flags=re.S)
            for line in b.replace("\\\n", " ").splitlines()
            if not line.lstrip().startswith("#")
            and (m := re.search(r"(?:^|\s|/)wingman (.*)$", line))
        ]
        lines += re.findall(r"`(?:\.venv/bin/)?wingman ([^`]+)`", text)
        for args in lines:
            args = " ".join(args.split())
            if re.search(r"[A-Z]{2,}|\.\.\.|\[|\||mylaw|damped|ci/", args):
                continue
            if args in {"ideal", "stability", "fly", "margins", "montecarlo", "identify"}:
                continue  # the command named in the text, not a command line
            found.append((page, args))
    return found


def test_every_quoted_command_parses_and_names_what_exists(tmp_path, monkeypatch):
    from wingman.validation.cli import _overrides, build_parser
    from wingman.validation.loop.scenario import load_aircraft, load_scenario

    commands = quoted_commands()
    assert len(commands) >= 40, len(commands)
    parser = build_parser()
    for page, args in commands:
        try:
            ns = parser.parse_args(shlex.split(args))
        except SystemExit as exc:  # --version and --help exit 0
            if exc.code:
                raise AssertionError(f"{page}: `wingman {args}` does not parse") from None
            continue
        if getattr(ns, "scenario", None) and ns.command != "margins":
            load_scenario(ns.scenario, _overrides(ns.set))
        if ns.command == "fly":
            load_aircraft(ns.aircraft)


def test_the_cheap_quoted_commands_run_and_table4_prints_the_figures_docs_quote(capsys):
    import json

    ran = 0
    for page, args in quoted_commands():
        argv = shlex.split(args)
        if argv[0] == "ideal" and "--sweep" not in argv:
            assert main([*argv, "--json"] if "--json" not in argv else argv) == 0, (page, args)
            assert json.loads(capsys.readouterr().out)["status"] == "ok", (page, args)
            ran += 1
    assert ran >= 8
    assert main(["table4", "--json"]) == 0
    ideal = json.loads(capsys.readouterr().out)["ideal"]
    rows = dict(
        re.findall(r"\| (\w+), Wingman \(a = [\d.]+\) \| ([^\n]+) \|", PAGES["docs/paper.md"])
    )
    assert set(rows) == {"Traditional", "Proposed"}
    for method, cells in rows.items():
        quoted = [float(c) for c in cells.split(" | ")]
        r = ideal[method.lower()]
        measured = [r[k][a] for k in ("iae", "itae") for a in "xyz"]
        for q, m in zip(quoted, measured, strict=True):
            assert abs(q - m) <= 0.05 + 1e-9, (method, q, m)  # quoted to 0.1
