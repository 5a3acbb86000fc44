import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))


def test_basic_cpg_runs_and_writes_its_figure_and_table(tmp_path):
    import basic_cpg

    basic_cpg.main(["--out", str(tmp_path), "--seconds", "2"])
    d = json.loads((tmp_path / "basic_cpg.json").read_text())
    assert [r["case"] for r in d["rows"]] == ["stand-alone", "Case I", "Case II", "Case III"]
    assert (tmp_path / "fig5_basic_cpg.png").stat().st_size > 1000
