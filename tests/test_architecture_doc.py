"""docs/architecture.md lists every module of the package (its module index is the map a newcomer reads)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _defines_something(path: Path) -> bool:
    return any(line.startswith(("def ", "class ")) for line in path.read_text().splitlines())


def test_the_architecture_page_lists_every_module_of_every_stage():
    text = (REPO / "docs" / "architecture.md").read_text()
    modules = [p.relative_to(REPO / "scod_bench").as_posix() for p in (REPO / "scod_bench").rglob("*.py")
               if p.name != "__init__.py" or _defines_something(p)]  # a package's docstring-only __init__ aside
    listed = [m for m in modules if m != "__init__.py" and f"`{m}`" not in text]
    assert listed == [], f"add to docs/architecture.md: {listed}"
