"""The documentation works: the problem-file reference's key tables are the ones generated from the key table
and list every key with its default, the "your own robot" walkthrough runs command by command, and every
script in examples/ runs."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from gaitopt.optimize.keys import KEYS, key_table, write_docs
from gaitopt.optimize.problem import DEFAULTS, TABLES

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
EXAMPLES = ROOT / "examples"
BIN = str(Path(sys.executable).parent)


def _env():
    return {**os.environ, "MPLBACKEND": "Agg", "PATH": BIN + os.pathsep + os.environ.get("PATH", "")}


def _rows(text):
    """``{key: [cells]}`` of the markdown table rows whose first cell is a `key`."""
    out = {}
    for line in text.splitlines():
        m = re.match(r"\|\s*`([a-z_.\[\]<>A-Z]+)`\s*\|(.*)\|\s*$", line)
        if m:
            out[m.group(1)] = [c.strip() for c in m.group(2).split("|")]
    return out


def test_readme_opens_with_its_two_commands_and_ci_runs_them():
    """The README opens with exactly its two commands (set up and run the main job; every test, both tiers), and
    .ci/run runs the same two (the install there quiet)."""
    text = (ROOT / "README.md").read_text()
    title, rest = text.split("\n", 1)
    assert title == "# gaitopt"
    assert rest.lstrip("\n").startswith("```sh\n"), "the README's first lines after its title are its commands"
    block = rest.lstrip("\n")[len("```sh\n"):].split("```", 1)[0]
    setup, tests = block.strip().splitlines()
    assert setup.endswith(".venv/bin/gaitopt solve problems/hexapod_tripod.toml") and "pip install -e '.[test]'" in setup
    assert tests == ".venv/bin/python -m pytest -n 2 --dist loadgroup --slow"
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line and not line.startswith("#")]
    assert setup.replace("pip install -e", "pip install -q -e") in ci
    assert ci[-1] == tests


def test_problem_file_reference_lists_every_key_with_its_default():
    rows = _rows((DOCS / "problem-files.md").read_text())
    for table, keys in TABLES.items():
        for key in ([table] if keys is None else [f"{table}.{k}" for k in keys]):
            assert key in rows, f"docs/problem-files.md has no row for `{key}`"
            assert len(rows[key]) == 4 and all(rows[key][:1]), key  # unit, default, allowed, meaning
    for table, defaults in DEFAULTS.items():
        for k, v in defaults.items():
            cell = rows[f"{table}.{k}"][1]
            want = ("true" if v else "false") if isinstance(v, bool) else (f'"{v}"' if isinstance(v, str) else repr(v))
            assert want in cell.replace("`", "") or (isinstance(v, float) and f"{v:g}" in cell), \
                f"`{table}.{k}`: default {want} not in {cell!r}"


def test_problem_file_reference_is_generated_from_the_key_table():
    """docs/problem-files.md is what ``python -m gaitopt.optimize.keys --write-docs`` writes: its key tables (and
    the list of structural keys) from KEYS, its prose as written."""
    text = (DOCS / "problem-files.md").read_text()
    assert text == write_docs(text), "run: python -m gaitopt.optimize.keys --write-docs docs/problem-files.md"
    for table in ("top-level", "machine", "gait", "terrain", "constraints", "cost", "solver", "structural"):
        assert f"<!-- keys: {table} -->\n{key_table(table)}\n<!-- /keys -->" in text, table
    rows = _rows(text)
    for name, key in KEYS.items():
        assert rows[name] == [key.unit_cell(), key.default_cell(), key.allowed_cell(), key.meaning_cell()], name
    assert "solver.expand" not in text
    assert "tilt: the angle between the body's up axis and the world's up" in rows["constraints.attitude"][3]
    out = subprocess.run([sys.executable, "-m", "gaitopt.optimize.keys", "--check", str(DOCS / "problem-files.md")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and not out.stderr, out.stderr


def test_key_tables_need_their_markers():
    with pytest.raises(ValueError, match="has no"):
        write_docs("<!-- keys: gait -->\n| old |\n")
    with pytest.raises(ValueError, match="no keys in table 'gaits'"):
        write_docs("<!-- keys: gaits -->\n<!-- /keys -->\n")
    with pytest.raises(ValueError, match="no '<!-- keys: TABLE -->' block for top-level, machine, terrain"):
        write_docs("<!-- keys: gait -->\n<!-- /keys -->\n")
    blocks = "".join(f"<!-- keys: {t} -->\nstale\n<!-- /keys -->\n"
                     for t in ("top-level", "machine", "gait", "terrain", "constraints", "cost", "solver"))
    written = write_docs("# prose\n" + blocks + "more prose\n")
    assert written.startswith("# prose\n<!-- keys: top-level -->\n| key | unit |") and written.endswith("more prose\n")
    assert "stale" not in written and write_docs(written) == written


def _blocks(path, lang):
    return re.findall(rf"```{lang}\n(.*?)```", path.read_text(), flags=re.S)


@pytest.mark.slow
def test_your_own_robot_walkthrough_runs(tmp_path):
    """Every ```sh block of docs/your-own-robot.md, in order, in an empty folder; then the Python block."""
    doc = DOCS / "your-own-robot.md"
    shell, python = _blocks(doc, "sh"), _blocks(doc, "python")
    assert len(shell) == 5 and len(python) == 1
    robots = {m for b in shell for m in re.findall(r"example-robot-data:(\S+)", b)}
    used = {m for p in (ROOT / "problems").glob("*.toml") for m in re.findall(r"example-robot-data:([^\"]+)",
                                                                               p.read_text())}
    assert robots and not robots & used  # a robot that no shipped problem uses
    for i, block in enumerate(shell):
        out = subprocess.run(["bash", "-euo", "pipefail", "-c", block], cwd=tmp_path, env=_env(),
                             capture_output=True, text=True, timeout=900)
        assert out.returncode == 0, f"block {i + 1}:\n{block}\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}"
    res = tmp_path / "results" / "go1_crawl"
    for name in ("report.html", "animation.gif", "force_profiles.svg", "trajectory.csv", "summary.json"):
        assert (res / name).is_file(), name
    assert (tmp_path / "results" / "go1_crawl_nominal" / "summary.json").is_file()
    lines = (tmp_path / "go1_plan.csv").read_text().splitlines()
    assert lines[0].startswith("time,phase,stance_FR,stance_FL,stance_RR,stance_RL,")
    import gaitopt

    nodes = gaitopt.load_result(res).n_nodes  # on the 500 Hz grid, each but the first twice (its left limit first)
    assert len(lines) == 1 + 1001 + nodes - 1  # 2 s at 500 Hz, both ends
    assert (tmp_path / "go1_gaitopt.urdf").read_text().lstrip().startswith("<")
    out = subprocess.run([sys.executable, "-c", python[0]], cwd=tmp_path, env=_env(), capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "FR_calf_joint_gdf" in out.stdout


def _example(name, *args, cwd):
    return subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd, env=_env(),
                          capture_output=True, text=True, timeout=900)


def test_examples_are_the_four_documented():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == ["custom_gait_table.py", "design_study.py",
                                                             "results_with_pandas.py", "sweep_custom_plot.py"]
    # (design_study.py runs in tests/test_design_study.py)


@pytest.mark.slow
def test_example_sweep_with_custom_plot(tmp_path):
    out = _example("sweep_custom_plot.py", "--speeds", "0.08", "0.1", "--out", "sw", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "2 of 2 points solved" in out.stdout
    J = [float(m) for m in re.findall(r"integral of J\* ([0-9.e-]+)", out.stdout)]
    assert len(J) == 2 and all(0.05 < j < 0.2 for j in J)
    assert (tmp_path / "sw" / "speed_tradeoff.png").stat().st_size > 10_000


@pytest.mark.slow
def test_example_custom_gait_table(tmp_path):
    out = _example("custom_gait_table.py", "--out", "custom", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "stance RM, RH, LF, LM" in out.stdout  # RF and LH up together first
    assert "result written to" in out.stdout, out.stdout[-3000:]
    import gaitopt

    res = gaitopt.load_result(tmp_path / "custom")
    assert res.stance.sum(axis=1).min() == 4  # four legs down at every node
    assert res.summary["problem"]["name"] == "hexapod_custom_tetrapod"


def test_example_results_with_pandas(tmp_path):
    out = _example("results_with_pandas.py", "--out", "plan.csv", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    m = re.search(r"sum of normal forces: mean ([0-9.]+) N, weight ([0-9.]+) N", out.stdout)
    assert m and float(m.group(1)) == pytest.approx(float(m.group(2)), rel=0.01)  # the feet carry the weight
    assert len((tmp_path / "plan.csv").read_text().splitlines()) == 1 + 101
