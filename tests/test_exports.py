"""Exports: one missing-value convention in every format, LaTeX that compiles, no Python reprs."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest
from wingman.validation.cli import main
from wingman.validation.output import FORMATS, OutOfRange, format_record, format_table

AWKWARD = pd.DataFrame(
    {
        "held_up_to": [1.5, np.nan, None],
        "p_not_held": [0.0123456, 1e-9, 3.0],
        "note & 50 %": ["a_b #1", "x^2 ~ $y$", "{c}"],
        "critical": [OutOfRange(">", 30.0), 2.25, OutOfRange("<", 0.0)],
        "ok": [True, False, True],
    }
)


def test_each_format_shows_missing_and_out_of_range_values_its_own_documented_way():
    table = format_table(AWKWARD, "table")
    assert "> 30" in table and "< 0" in table and "nan" not in table.lower()
    markdown = format_table(AWKWARD, "markdown")
    assert "nan" not in markdown.lower() and "None" not in markdown and "> 30" in markdown
    assert "1.235e-02" not in markdown and "0.01235" in markdown  # 4 significant figures
    rows = json.loads(format_table(AWKWARD, "json"))
    assert rows[1]["held_up_to"] is None and rows[0]["critical"] is None  # strict JSON: null
    assert rows[1]["critical"] == 2.25 and rows[1]["ok"] is False
    csv_lines = format_table(AWKWARD, "csv").splitlines()
    assert csv_lines[0].startswith("held_up_to,p_not_held")
    assert csv_lines[2].startswith(",1e-09,")  # every digit; a missing value empty
    assert csv_lines[1].split(",")[3] == ""  # the out-of-range value has no number
    with pytest.raises(ValueError, match="unknown table format"):
        format_table(AWKWARD, "html")


def test_latex_escapes_text_and_names_its_packages():
    tex = format_table(AWKWARD, "latex")
    assert tex.splitlines()[0] == "% wingman table: needs \\usepackage{booktabs} in the preamble"
    for raw, escaped in (("held_up_to", r"held\_up\_to"), ("&", r"\&"), ("%", r"\%"), ("#", r"\#")):
        assert escaped in tex, raw
    assert "held_up_to" not in tex and " 50 %" not in tex


def test_a_record_prints_as_key_value_rows_and_tables_never_as_a_repr():
    record = {"iae": {"x": 1.0, "y": 2.5}, "modes": [{"k": 1, "rate": -0.25}], "v": None}
    text = format_record(record, "table")
    assert "iae.x" in text and "modes:" in text and "{" not in text and "None" not in text
    csv = format_record(record, "csv")
    assert "modes.0.rate,-0.25" in csv and "v," in csv


def _compile(tmp_path, body: str) -> None:
    doc = tmp_path / "t.tex"
    preamble = "\\documentclass{article}\n\\usepackage{booktabs}\n\\begin{document}\n"
    doc.write_text(f"{preamble}{body}\n\\end{{document}}\n")
    done = subprocess.run(
        ["pdflatex", "-interaction=nonstopmode", "-halt-on-error", doc.name],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout[-2000:]


@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="pdflatex not installed (CI has it)")
def test_every_latex_export_compiles_with_pdflatex(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    scenario = tmp_path / "short.toml"
    scenario.write_text(
        'base = "small-signal"\n[simulation]\nhorizon_s = 2.0\n[criterion]\ncap_s = 2.0\n'
        "window_s = 2.0\n"
    )
    spec.write_text('base = "short.toml"\nplants = ["ideal"]\nn = 2\n')
    commands = {
        "awkward": None,
        "table4": ["table4", "--format", "latex"],
        "margins": [
            "margins",
            "small-signal",
            "--plant",
            "ideal",
            "--axis",
            "coupling=0:1:0.5",
            "--format",
            "latex",
        ],
        "montecarlo": [
            "montecarlo",
            str(spec),
            "--workers",
            "1",
            "--out",
            str(tmp_path / "mc"),
            "--format",
            "latex",
        ],
        "ideal": ["ideal", "paper", "--format", "latex"],
    }
    for name, argv in commands.items():
        if argv is None:
            tex = format_table(AWKWARD, "latex")
        else:
            assert main(argv) == 0, name
            tex = capsys.readouterr().out
        assert "\\begin{tabular}" in tex, name
        (tmp_path / name).mkdir()
        _compile(tmp_path / name, tex)


def test_every_format_is_offered_by_every_command_that_prints_a_table():
    from wingman.validation.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in ("ideal", "stability", "fly", "margins", "montecarlo", "table4"):
        action = next(a for a in sub.choices[name]._actions if a.dest == "format")
        assert tuple(action.choices) == FORMATS, name


@pytest.mark.parametrize(
    ("argv", "hint"),
    [
        (["fli", "paper"], "did you mean fly?"),
        (["ideal", "papr"], "did you mean paper?"),
        (["ideal", "paper", "--set", "controller.coupling_gian=1"], "did you mean coupling_gain?"),
        (["ideal", "paper", "--set", "controler.law=x"], "did you mean controller?"),
        (["margins", "paper", "--plant", "pointmas"], "did you mean pointmass?"),
    ],
)
def test_a_misspelt_name_gets_the_closest_one(argv, hint, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert hint in err and len(err.strip().splitlines()) == 1


def test_margins_search_the_point_mass_on_its_own(capsys):
    argv = ["margins", "small-signal", "--plant", "pointmass", "--axis", "coupling=0:1:0.5"]
    assert main([*argv, "--format", "csv"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("axis,plant,reading,critical") and len(lines) == 2
    assert lines[1].startswith("coupling,pointmass:c172p,held,,1.0,")  # > 1: no number in CSV
