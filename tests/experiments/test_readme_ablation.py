"""The README's ablation example, run exactly as printed there: two PlannerConfigs on 5 seeded episodes of
the built-in straight set-up, a resumable results store and a printed table."""
from __future__ import annotations

import re
from pathlib import Path

from ffjax.experiment import ResultsStore

README = Path(__file__).resolve().parents[2] / "README.md"


def readme_example() -> str:
    text = README.read_text()
    marker = text.index("An ablation study as a user writes it")
    return re.search(r"```python\n(.*?)```", text[marker:], re.S).group(1)


def test_the_example_is_short_and_imports_only_the_public_api():
    code = readme_example()
    assert len(code.strip().splitlines()) <= 20
    imports = re.findall(r"^(?:from|import) (\S+)", code, re.M)
    assert imports and all(m.startswith("ffjax") and "._" not in m for m in imports)


def test_the_readme_ablation_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exec(compile(readme_example(), str(README), "exec"), {"__name__": "__main__"})
    table = capsys.readouterr().out
    rows = ResultsStore(tmp_path / "results" / "my_ablation" / "results.sqlite").rows
    assert sorted((r["point"], r["seed"]) for r in rows) == sorted(
        (p, s) for p in ("full", "one_level") for s in range(5))
    assert all(r["outcome"] in ("success", "collision", "offroad", "timeout") for r in rows)
    # level 1 only: the highest level a cycle reaches is level 1 or the emergency level after it
    assert all(int(r["max_level"]) <= 2 for r in rows if r["point"] == "one_level")
    lines = table.strip().splitlines()
    assert lines[0].split()[:2] == ["config", "n"]
    assert [line.split()[:2] for line in lines[1:]] == [["full", "5"], ["one_level", "5"]]
    # a rerun finds every row done: nothing is run again, the table is the same
    exec(compile(readme_example(), str(README), "exec"), {"__name__": "__main__"})
    assert capsys.readouterr().out == table
    assert len(ResultsStore(tmp_path / "results" / "my_ablation" / "results.sqlite").rows) == 10
