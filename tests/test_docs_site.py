"""The site's own files: scripts and styles bundled (no other host), nav pages present."""

from __future__ import annotations

from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _config() -> dict:
    return yaml.safe_load((ROOT / "mkdocs.yml").read_text())


def test_extra_scripts_and_styles_are_files_of_the_site():
    config = _config()
    assets = list(config.get("extra_javascript", [])) + list(config.get("extra_css", []))
    assert any("katex" in str(asset) for asset in assets)
    for asset in assets:
        path = asset if isinstance(asset, str) else asset["path"]
        assert not path.startswith(("http://", "https://", "//")), path
        assert (DOCS / path).is_file(), path


def test_no_web_fonts_from_another_host():
    assert _config()["theme"].get("font") is False  # material would load Google Fonts


def test_katex_fonts_are_bundled():
    css = (DOCS / "assets" / "katex" / "katex.min.css").read_text()
    assert "https://" not in css and "http://" not in css
    fonts = sorted((DOCS / "assets" / "katex" / "fonts").glob("*.woff2"))
    assert fonts and all(f"fonts/{font.name}" in css for font in fonts)


def _pages(nav) -> list[str]:
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, dict):
        return [page for value in nav.values() for page in _pages(value)]
    return [page for item in nav or [] for page in _pages(item)]


def test_every_nav_page_exists():
    pages = _pages(_config()["nav"])
    for page in ("troubleshooting.md", "citation.md", "licence.md", "changelog.md"):
        assert page in pages
    for page in pages:
        assert (DOCS / page).is_file(), page
