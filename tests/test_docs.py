"""The documentation stands on its own: the docs site builds strictly (every warning an error) and offline, the
generated pages hold what the code defines, the package cites its own docs (not a file outside the repository),
and the README stays short with the test command `.ci/run` runs."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


def _build(config: Path, site: Path):
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config), "-d", str(site)],
                          capture_output=True, text=True, cwd=config.parent, env=env, timeout=600)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    proc = _build(ROOT / "mkdocs.yml", out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "WARNING" not in proc.stderr, proc.stderr
    return out


@pytest.mark.slow
def test_site_builds_with_the_generated_reference(site):
    from dp_hev.model.parameter_reference import parameter_keys
    keys = (site / "keys" / "index.html").read_text()
    for row in parameter_keys():                          # the key table is generated from the records
        assert row["key"] in keys, row["key"]
    api = (site / "api" / "index.html").read_text()
    for name in ("dp_hev.dp.solver.solve", "dp_hev.dp.grid.Grid", "dp_hev.mission.scenario.Scenario",
                 "dp_hev.runs.store.open_run"):
        assert f'id="{name}"' in api, name
    from dp_hev.cli.app import build_parser
    cli = (site / "cli" / "index.html").read_text()           # every command's --help, from the parser itself
    commands = next(a for a in build_parser()._actions if a.dest == "command").choices
    for name in commands:
        assert f"usage: dp-hev {name}" in cli, name
    model = (site / "model" / "index.html").read_text()
    assert all(f"§{n}" in model for n in range(1, 7))
    import json                                               # every notebook rendered as a page, its code shown
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        page = (site / "notebooks" / nb.stem / "index.html").read_text()
        cells = json.loads(nb.read_text())["cells"]
        code = next(c for c in cells if c["cell_type"] == "code" and "import" in "".join(c["source"]))
        first = next(line.strip() for line in "".join(code["source"]).splitlines() if line.startswith("import"))
        assert first.split()[1] in page, (nb.name, first)


@pytest.mark.slow
def test_a_broken_link_fails_the_build(tmp_path):
    # negative control: the strict build is what catches a page that links nowhere
    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    shutil.copy(ROOT / "mkdocs.yml", tmp_path / "mkdocs.yml")
    (tmp_path / "docs" / "index.md").write_text((ROOT / "docs" / "index.md").read_text()
                                                 + "\n[nowhere](no-such-page.md)\n")
    proc = _build(tmp_path / "mkdocs.yml", tmp_path / "site")
    assert proc.returncode != 0 and "no-such-page.md" in proc.stdout + proc.stderr


def test_the_package_cites_its_own_docs():
    cited = set()
    for folder in ("dp_hev", "grids", "scenarios"):
        for p in (ROOT / folder).rglob("*"):
            if p.suffix not in {".py", ".toml"}:
                continue
            text = p.read_text()
            assert "MODEL.md" not in text and "../shared" not in text, p
            cited |= set(re.findall(r"docs/([\w-]+\.md)", text))
    assert "model.md" in cited
    for page in cited:
        assert (ROOT / "docs" / page).exists(), page


def test_nothing_points_outside_the_repository_and_every_readme_link_exists():
    """The acceptance's ``grep -r "shared/" dp_hev README.md docs`` finds nothing; the README's links resolve."""
    files = [ROOT / "README.md", *(ROOT / "docs").rglob("*.md"), *(ROOT / "dp_hev").rglob("*.py"),
             *(ROOT / "dp_hev").rglob("*.toml")]
    hits = [str(p.relative_to(ROOT)) for p in files if "shared/" in p.read_text()]
    assert not hits, hits
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", (ROOT / "README.md").read_text())
    local = [ln for ln in links if "://" not in ln and not ln.startswith("mailto:")]
    assert "docs/index.md" in local
    missing = [ln for ln in local if not (ROOT / ln).exists()]
    assert not missing, missing


def test_readme_is_short_and_runs_the_ci_command():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line.startswith("python3 -m venv")]
    assert len(ci) == 1 and ci[0] in readme


@pytest.mark.slow
def test_the_training_example_runs_and_stays_above_the_optimum(capsys):
    """docs/train-an-agent.md's loop, as printed there: the tuned policy's return against the DP baseline."""
    page = (ROOT / "docs" / "train-an-agent.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", page, flags=re.S)
    code = next(b for b in blocks if "def episode" in b)
    exec(compile(code, "train-an-agent.md", "exec"), {"__name__": "docs_example"})
    out = capsys.readouterr().out
    ret = float(re.search(r"return (-?[\d.]+) g-equivalent", out).group(1))
    m = re.search(r"DP baseline: ([\d.]+) g \(\+- ([\d.]+) g\)", out)
    fuel, err = float(m.group(1)), float(m.group(2))
    assert -ret >= fuel - err                  # no policy beats the global optimum (within its estimate)
    assert f"return {ret:.1f}" in page         # the page shows what the code prints


def test_the_error_page_fails_a_case_it_does_not_list_and_a_reworded_message(monkeypatch, tmp_path):
    """docs/errors.md is kept true by the bad-input tests (tests/error_page.py): negative controls, and the page's
    rows read back as written."""
    import subprocess as sp
    from tests import error_page as ep
    rows = ep.read_page()
    assert len(rows) >= 150
    case = "tests/cli/test_bad_input.py::test_bad_input[scenario file missing]"
    assert f"{case}#1" in rows and "not found" in rows[f"{case}#1"][1]
    proc = sp.CompletedProcess(["dp-hev", "info", "nope.toml"], 2, "", "")
    monkeypatch.delenv("DP_HEV_RECORD_ERRORS", raising=False)
    monkeypatch.setattr(ep, "_ordinal", {})
    monkeypatch.setenv("PYTEST_CURRENT_TEST", f"{case} (call)")
    with pytest.raises(AssertionError, match="reads differently"):
        ep.check_documented(proc, "dp-hev: error: nope.toml: something else")
    monkeypatch.setenv("PYTEST_CURRENT_TEST", "tests/cli/test_new.py::test_a_new_case (call)")
    with pytest.raises(AssertionError, match="does not list"):
        ep.check_documented(proc, "dp-hev: error: new")
    page = tmp_path / "errors.md"
    page.write_text(ep.PAGE.read_text())
    ep.write_page(rows, page)
    assert ep.read_page(page) == rows
