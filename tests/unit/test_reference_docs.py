"""docs/scenes.md is generated from the declarations and must be up to date."""

from pathlib import Path

from swimhpc.scene.reference import reference


def test_scene_reference_is_current():
    doc = Path(__file__).resolve().parents[2] / "docs" / "scenes.md"
    assert doc.read_text() == reference(), (
        "docs/scenes.md is stale: run `python -m swimhpc.scene.reference > docs/scenes.md`")
