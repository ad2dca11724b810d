"""``./run demo --docs``: the demo's summary.json and demo.png land where the documentation reads them."""

from __future__ import annotations

import json

import pytest

from hydrodrive_ros.commands import demo
from hydrodrive_ros.errors import UserError


def test_docs_copy_puts_summary_and_plot_into_the_figure_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    paths = {"summary": out / "summary.json", "plot": out / "demo.png", "bus_log": out / "bus.log"}
    paths["summary"].write_text(json.dumps({"wheels": {"wheel_1": {"iae_m": 1.5}}}))
    paths["plot"].write_bytes(b"\x89PNG")
    paths["bus_log"].write_text("(0.0) vcan0 0CF00400#FF\n")
    (tmp_path / "figures").mkdir()
    written = demo.copy_to_docs(paths, tmp_path / "figures" / "demo")
    assert sorted(p.name for p in written) == ["demo.png", "summary.json"]
    assert json.loads((tmp_path / "figures" / "demo" / "summary.json").read_text())["wheels"]["wheel_1"]["iae_m"] == 1.5
    assert not (tmp_path / "figures" / "demo" / "bus.log").exists()


def test_docs_copy_outside_the_source_tree_is_a_one_line_error(tmp_path):
    with pytest.raises(UserError, match="--docs: .* does not exist"):
        demo.copy_to_docs({}, tmp_path / "no-docs" / "figures" / "demo")


def test_docs_dir_is_the_documentation_figure_folder():
    assert demo.DOCS_DIR.parts[-3:] == ("docs", "figures", "demo")
    assert (demo.DOCS_DIR.parent / "analysis.json").is_file()
