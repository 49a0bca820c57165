"""The README states only numbers that result files hold, and opens with the two commands."""

from __future__ import annotations

from .scripts import ROOT, validation_script


def _numbers():
    return validation_script("readme_numbers")


def test_readme_numbers_come_from_the_result_files():
    numbers = _numbers()
    readme = (ROOT / "README.md").read_text()
    for begin, end, render in numbers.BLOCKS:
        assert numbers.section(readme, begin, end) == render(), (
            f"README.md's {begin} block disagrees with validation/results/: run python "
            "validation/readme_numbers.py --write after the commands that wrote the results")
    for path, begin, end, render in numbers.DOC_BLOCKS:
        assert numbers.section(path.read_text(), begin, end) == render(), (
            f"{path.name}'s {begin} block disagrees with validation/results/")


def test_a_changed_result_is_caught(tmp_path):
    numbers = _numbers()
    import json
    import shutil

    shutil.copytree(ROOT / "validation" / "results", tmp_path / "r",
                    ignore=shutil.ignore_patterns("runs", "*.npz", "*.png"))
    f = tmp_path / "r" / "cross_validation.json"
    data = json.loads(f.read_text())
    data["quantities"]["G"]["max"] *= 1.5
    f.write_text(json.dumps(data))
    assert numbers.section((ROOT / "README.md").read_text()) != numbers.render(tmp_path / "r")


def test_readme_opens_with_the_two_commands():
    head = (ROOT / "README.md").read_text().split("```")[1]
    assert "pip install -e . && crusher-pin reproduce" in head
    assert 'pip install -e ".[test]" && python -m pytest -q' in head
