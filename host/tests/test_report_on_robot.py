"""`bipedq report` rewrites docs/replication.md whole; its section on learning on the robot links
the findings page where those measurements are kept (the report reads runs, never markdown)."""
from __future__ import annotations

from pathlib import Path

from bipedq import paths
from bipedq.experiments.report import markdown, on_robot_section


def test_the_section_links_the_findings_page_from_where_the_report_is():
    for doc, link in ((paths.ROOT / "docs" / "replication.md", "experiments/learning-on-the-robot.md"),
                      (paths.ROOT / "docs" / "bioloid" / "replication.md", "../experiments/learning-on-the-robot.md")):
        lines = on_robot_section(doc)
        assert lines[0] == f"## {markdown.ON_ROBOT_TITLE}"
        assert f"]({link})" in "\n".join(lines)
        assert (doc.parent / link).resolve() == (paths.ROOT / markdown.ON_ROBOT_PAGE).resolve()
    assert (paths.ROOT / markdown.ON_ROBOT_PAGE).is_file(), "the findings page the report links is gone"


def test_the_report_quotes_no_prose_of_docs(tmp_path):
    # whatever docs/learning_on_robot.md or the findings page says, the section is the same link
    lines = on_robot_section(tmp_path / "replication.md")
    assert len(lines) == 4 and Path(lines[2].rsplit("(", 1)[1].rstrip(").")).name == "learning-on-the-robot.md"


def test_the_committed_reports_hold_the_section():
    for doc in (paths.ROOT / "docs" / "replication.md", paths.ROOT / "docs" / "bioloid" / "replication.md"):
        assert f"## {markdown.ON_ROBOT_TITLE}" in doc.read_text().splitlines()
