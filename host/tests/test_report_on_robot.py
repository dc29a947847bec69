"""`bipedq report` rewrites docs/replication.md whole; its section on learning on the robot
(issue 14) is quoted from the marked parts of docs/learning_on_robot.md, so it survives."""
from __future__ import annotations

from pathlib import Path

from bipedq import paths
from bipedq.report import markdown, on_robot_section

SOURCE = f"""# Learning on the robot

intro, not quoted

## Experiments

{markdown.ON_ROBOT_BEGIN}
Some text.

### Through the firmware in QEMU

| a | b |
|---|---|
| 1 | 2 |
{markdown.ON_ROBOT_END}

## After, not quoted

{markdown.ON_ROBOT_BEGIN}
### The targets
- second part
{markdown.ON_ROBOT_END}
not quoted either
"""


def test_the_marked_parts_are_quoted_under_their_own_heading():
    lines = markdown.on_robot_lines(SOURCE, "learning_on_robot.md")
    text = "\n".join(lines)
    assert lines[0] == f"## {markdown.ON_ROBOT_TITLE}"
    assert "[learning_on_robot.md](learning_on_robot.md)" in text
    assert "Some text." in text and "| 1 | 2 |" in text
    assert "### Through the firmware in QEMU" in lines
    assert "intro, not quoted" not in text and "After, not quoted" not in text
    assert "not quoted either" not in text
    assert lines.index("### The targets") > lines.index("| 1 | 2 |"), "the parts in their order"
    assert "- second part" in lines
    assert markdown.ON_ROBOT_BEGIN not in text and markdown.ON_ROBOT_END not in text


def test_level_2_headings_move_below_the_section():
    src = SOURCE.replace("### Through", "## Through")
    assert "### Through the firmware in QEMU" in markdown.on_robot_lines(src)


def test_without_markers_or_file_the_section_links_the_doc():
    for src in (None, "# no markers here"):
        lines = markdown.on_robot_lines(src, "learning_on_robot.md")
        assert lines[0] == f"## {markdown.ON_ROBOT_TITLE}"
        assert "[learning_on_robot.md](learning_on_robot.md)" in "\n".join(lines)


def test_the_report_quotes_the_kept_doc_and_replication_md_holds_it():
    doc = paths.ROOT / "docs" / "replication.md"
    lines = on_robot_section(doc)
    assert len(lines) > 10, "docs/learning_on_robot.md lost its replication.md markers"
    assert "QEMU" in "\n".join(lines)
    assert f"## {markdown.ON_ROBOT_TITLE}" in Path(doc).read_text().splitlines()
