"""The generated documents match the code they describe."""

from pathlib import Path

from ciliahop.config import KEYS, reference_markdown

ROOT = Path(__file__).resolve().parent.parent


def test_config_reference_is_current():
    # Regenerate from the project's root, in Python:
    #     from pathlib import Path; from ciliahop.config import reference_markdown
    #     Path("docs/config.md").write_text(reference_markdown())
    assert (ROOT / "docs" / "config.md").read_text() == reference_markdown()


def test_config_reference_lists_every_key():
    text = (ROOT / "docs" / "config.md").read_text()
    assert all(f"`{key}`" in text for key in KEYS)
    assert len(KEYS) >= 40
