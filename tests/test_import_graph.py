"""scripts/import_graph.py: the edges it counts, and the repository's graph has the layers' shape."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("import_graph", ROOT / "scripts" / "import_graph.py")
import_graph = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(import_graph)


def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_edges_count_modules_and_skip_type_checking_and_own_package(tmp_path):
    _write(
        tmp_path,
        {
            "studies/__init__.py": "",
            "studies/a.py": "from annotator.models import Take\nimport django.db\n",
            "studies/b.py": "def f():\n    from annotator import services\n",
            "studies/c.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import runs\n",
            "studies/d.py": "from . import a\nfrom studies import b\n",
            "annotator/__init__.py": "",
            "core_model/runs/x.py": "import annotator\n",
        },
    )
    edges = import_graph.import_graph(tmp_path)
    assert edges == {
        ("studies", "annotator"): 2,  # a function-level import counts, TYPE_CHECKING does not
        ("studies", "django"): 1,
        ("core_model.runs", "annotator"): 1,
    }
    chart = import_graph.mermaid(edges)
    assert chart.splitlines()[0] == "flowchart TD"
    assert "    studies -->|2| annotator" in chart.splitlines()
    assert "    core_model_runs[core_model.runs]" in chart.splitlines()


def test_the_repository_graph_has_no_cycle_and_a_pure_core():
    edges = import_graph.import_graph(ROOT)
    assert edges, "no edge found: the walk read nothing"
    assert not {target for source, target in edges if source == "core_model"}
    assert not {(a, b) for a, b in edges if (b, a) in edges}
