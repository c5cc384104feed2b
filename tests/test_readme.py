"""README's Python API snippet runs as written, in a fresh folder."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_api_snippet_runs(tmp_path, monkeypatch, capsys):
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## The Python API"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {"__name__": "__readme__"})
    out = capsys.readouterr().out.splitlines()
    verdict, status, a2 = out[0].split()[0], out[0].split()[1], float(out[0].split()[2])
    assert verdict == "calibrated" and status == "Solve_Succeeded"
    assert abs(a2 - (-0.2982)) < 0.05  # Table 2's a2 deviation, within a few std
    assert 0 < float(out[1]) < 0.05  # the Monte-Carlo spread of a2 [mm]
    assert (tmp_path / "result.json").exists() and (tmp_path / "campaign.csv").exists()


def test_readme_starts_with_the_two_setup_commands():
    lines = README.read_text(encoding="utf-8").splitlines()
    block = lines[lines.index("```bash") + 1: lines.index("```bash") + 3]
    assert block == ['pip install . && symcal demo', 'pip install ".[test]" && pytest']


def test_readme_fits_on_a_screen_and_links_into_the_docs():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    assert 'pip install ".[docs]" && python -m sphinx -W -b html docs docs/_build/html' in text
    root = README.parent
    for target in re.findall(r"\]\((docs/[^)#]+)\)", text):
        assert (root / target).is_file(), target  # every link into the docs resolves
