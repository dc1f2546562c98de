"""The README's Python snippets run as written (from the repository root, where its paths point)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _snippets(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(encoding="utf-8"), flags=re.S)


@pytest.mark.parametrize("index", range(len(_snippets(ROOT / "README.md"))))
def test_a_readme_snippet_runs_as_written(index, monkeypatch):
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(_snippets(ROOT / "README.md")[index], f"README.md python snippet {index + 1}", "exec"), namespace)
    if "pl" in namespace:  # the placement of the Python API section: the paper's gain (37) [Cao2011, eq. 37]
        K = np.asarray(namespace["pl"].K)
        A, B = namespace["sub"].A, namespace["sub"].B
        poles = np.sort_complex(np.linalg.eigvals(A - B @ K))
        assert np.allclose(poles, np.sort_complex([-6137 + 6939j, -6137 - 6939j]), rtol=1e-9)
        assert namespace["vehicle_2"].body.length > 0 and namespace["op_2"].speed > 0


def test_the_readme_has_its_python_api_snippet():
    # the parametrized test above runs nothing if the snippets are gone: their number is checked here
    assert len(_snippets(ROOT / "README.md")) == 1
