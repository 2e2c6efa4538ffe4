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


def test_results_summary_table_is_generated_from_the_core_and_current():
    # The table between the markers in docs/results.md is ciliahop.schema's
    # results_summary_markdown(): regenerate it from there.
    from ciliahop.schema import SUMMARY_DEFINITIONS, results_summary_markdown, summary_names

    names = [name for name, _ in summary_names()]
    assert set(names) == set(SUMMARY_DEFINITIONS), "a summary figure without a definition"
    assert names[:3] == ["duration_s", "mean_velocity_m_s", "displacement_m"]
    assert dict(summary_names())["hop_count"] == "int"
    text = (ROOT / "docs" / "results.md").read_text()
    assert results_summary_markdown() in text
    # the summary of a run has exactly the core's figures
    import ciliahop

    assert list(ciliahop.simulate(0.01).summary) == names
