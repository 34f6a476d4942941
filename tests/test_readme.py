"""README stays true: its parameter table lists every parameter with its current default."""
from pathlib import Path

import fastfeat

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_parameter_table_matches_parameters():
    for name, default, help_, _ in fastfeat.Parameters.describe():
        assert f"| `{name}` | `{default!r}` | {help_} |" in README, name


def test_readme_opens_with_the_two_commands():
    block = README.split("```bash\n", 1)[1].split("```", 1)[0].strip().splitlines()
    assert len(block) == 2 and "fastfeat demo" in block[0] and "pytest" in block[1]


def test_readme_links_and_pictures_exist():
    import re

    root = Path(__file__).resolve().parents[1]
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", README)
    local = [t for t in targets if "://" not in t]
    assert "docs/robust.md" in local and "docs/ahn3_features.png" in local
    assert [t for t in local if not (root / t).exists()] == []
