"""The docs' references against what they describe: the result JSON Schema against real
results, and the CLI reference (built by Sphinx from the parser) against ``--help``."""

import contextlib
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import symcal

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = ROOT / "symcal" / "fit" / "result.schema.json"


def _results(tmp_path):
    model = symcal.load_model("tx60")
    clean, _ = symcal.simulate_campaign(model, None, symcal.SimulationSettings(
        sigma=0, sigma_z=0, seed=0))
    campaign = clean.with_xyz(symcal.add_noise(clean, 0.02, 0.05, np.random.default_rng(0)))
    problem = symcal.Identification(model, campaign)
    out = {}
    for name, opts in (("calibrated", symcal.SolveOptions(sigma_point=0.02)),
                       ("not converged", symcal.SolveOptions(sigma_point=0.02, ipopt={"max_iter": 1})),
                       ("poor fit", symcal.SolveOptions(sigma_point=0.002))):
        result = problem.solve(opts)
        result.to_json(tmp_path / f"{name}.json")
        out[name] = json.loads((tmp_path / f"{name}.json").read_text())
    return out


def test_the_result_schema_holds_for_real_results(tmp_path):
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(SCHEMA.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    results = _results(tmp_path)
    assert {r["verdict"] for r in results.values()} >= {"calibrated", "not converged"}
    for name, data in results.items():
        jsonschema.validate(data, schema, cls=jsonschema.Draft202012Validator)
    # and it can fail: a result with a parameter that lacks its std is refused
    bad = json.loads(json.dumps(results["calibrated"]))
    del bad["parameters"]["a2"]["std"]
    with pytest.raises(jsonschema.ValidationError, match="'std' is a required property"):
        jsonschema.validate(bad, schema, cls=jsonschema.Draft202012Validator)


def _help_options(argv):
    """Every option string and subcommand that ``symcal ARGV --help`` prints."""
    from symcal.cli.main import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        main([*argv, "--help"])
    text = out.getvalue()
    opts = set(re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)", text.split("options:")[-1]))
    subs = re.findall(r"positional arguments:\n\s+\{([\w,-]+)\}", text)
    return opts, (subs[0].split(",") if subs else [])


def test_the_cli_reference_covers_every_subcommand_and_option(tmp_path):
    """Sphinx builds the CLI page (text builder) from the parser; every subcommand, found by
    walking ``--help`` itself, has its section, and every option its help lists is in it."""
    pytest.importorskip("sphinx")
    src = tmp_path / "src"
    src.mkdir()
    (src / "conf.py").write_text(
        f"import sys\nsys.path[:0] = [{str(ROOT)!r}, {str(ROOT / 'docs' / '_ext')!r}]\n"
        "extensions = ['myst_parser', 'symcal_cli']\nsuppress_warnings = ['myst.xref_missing']  # its link to exit_codes.md\n")
    (src / "index.md").write_text((ROOT / "docs" / "reference" / "cli.md").read_text())
    subprocess.run([sys.executable, "-m", "sphinx", "-W", "-q", "-b", "text", str(src),
                    str(tmp_path / "out")], check=True, cwd=ROOT)
    page = (tmp_path / "out" / "index.txt").read_text()
    sections = re.split(r"\n(?=symcal[\w -]*\n[=\-~^\"*+#]{3,}\n)", page)
    by_name = {s.splitlines()[0].strip(): s for s in sections if s.startswith("symcal")}
    todo, seen = [[]], 0
    while todo:
        argv = todo.pop()
        opts, subs = _help_options(argv)
        name = " ".join(["symcal", *argv])
        assert name in by_name, f"no section for `{name}` in the CLI reference"
        missing = sorted(o for o in opts if o not in by_name[name])
        assert not missing, f"`{name}`: options missing from the reference: {missing}"
        todo += [argv + [s] for s in subs]
        seen += 1
    assert seen >= 20  # every command of symcal, urdf import/export and camera calibrate too
