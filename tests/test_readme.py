"""README runs, is short and quotes docs/bench.md; docs/config.md is current."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_readme_library_example_runs(capsys):
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Use it from Python\s+```python\n(.*?)```", text, re.S).group(1)
    assert len(block.strip().splitlines()) <= 12
    exec(compile(block, "README.md", "exec"), {})
    assert "centroid" in capsys.readouterr().out


def test_config_reference_is_current():
    import importlib.util

    spec = importlib.util.spec_from_file_location("config_reference", ROOT / "tools" / "config_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert (ROOT / "docs" / "config.md").read_text() == module.render(), "run python tools/config_reference.py"


def test_readme_is_short_and_its_performance_figures_come_from_docs_bench_md():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 220
    section = re.search(r"## Performance\n(.*?)\n## ", text, re.S).group(1)
    bench = re.sub(r"(?<=\d)[  ](?=\d{3}\b)", "", (ROOT / "docs" / "bench.md").read_text())
    figures = set(re.findall(r"\d[\d  ]*(?:\.\d+)?", section.split("| what |", 1)[1]))
    missing = sorted(f for f in figures if re.sub(r"[  ]", "", f.strip()) not in bench)
    assert not missing, f"README's performance figures not in docs/bench.md: {missing}"
