"""The README is a front page whose every link resolves; the docs site's links are checked by
`mkdocs build --strict` in CI (.ci/run)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(([^)\s]+)\)")


def slug(heading: str) -> str:
    """The anchor GitHub and MkDocs give a heading: lower case, punctuation dropped, spaces → -."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    return {slug(line.lstrip("#")) for line in path.read_text().splitlines()
            if line.startswith("#")}


def local_links(path: Path):
    for target in LINK.findall(path.read_text()):
        if not re.match(r"[a-z]+://", target):
            yield target


def test_readme_is_a_front_page_of_at_most_250_lines():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250


def test_every_readme_link_resolves_to_a_file_and_heading():
    broken = []
    for target in local_links(ROOT / "README.md"):
        file, _, anchor = target.partition("#")
        path = ROOT / "README.md" if not file else ROOT / file
        if not path.exists():
            broken.append(target)
        elif anchor and path.suffix == ".md" and anchor not in anchors(path):
            broken.append(target)
    assert not broken, f"README links that do not resolve: {broken}"


def test_slug_matches_the_anchor_style_the_links_use():
    assert slug("The simulator") == "the-simulator"
    assert slug("Table 1, tight clusters") == "table-1-tight-clusters"
