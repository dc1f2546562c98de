"""Sources that can be checked: every citation key in the source and the docs is listed in docs/references.md."""

import re
from pathlib import Path

import pytest

#: Checks of the source text (citations in src/ and docs/): meaningless on mutated source, not in the mutation run.
pytestmark = pytest.mark.source

ROOT = Path(__file__).resolve().parents[1]
#: A citation: ``[Key]``, ``[Key, eq. 3]``, ``[Key1; Key2]`` (a key is capitalised letters then a year).
CITATION = re.compile(r"\[([A-Z][A-Za-z]*[0-9]{4}[a-z]?(?:[,;\s][^\]\[]*)?)\]")
KEY = re.compile(r"(?:^|;\s*)([A-Z][A-Za-z]*[0-9]{4}[a-z]?)(?=[,;\s]|$)")


def _cited():
    keys = {}
    for path in list((ROOT / "src").rglob("*.py")) + list((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]:
        if path.name == "references.md":
            continue
        for citation in CITATION.findall(path.read_text(encoding="utf-8")):
            for key in KEY.findall(citation):
                keys.setdefault(key, path.relative_to(ROOT))
    return keys


def test_every_cited_key_is_listed():
    listed = set(re.findall(r"\*\*\[([A-Za-z]+[0-9]{4}[a-z]?)\]\*\*", (ROOT / "docs" / "references.md").read_text()))
    cited = _cited()
    missing = {k: str(p) for k, p in cited.items() if k not in listed}
    assert not missing, f"cited but not in docs/references.md: {missing}"
    assert {"Cao2011", "DK2003", "KNV1985", "TitsYang1996", "Hairer1993", "Bellen2003", "Varga1981", "VanDooren1981",
            "Byers1988", "BoydBalakrishnan1990", "Wilkinson1965"} <= set(cited)


def test_citation_pattern_finds_every_form():
    text = "see [Cao2011, eq. 3], [DK2003] and [Byers1988; BoydBalakrishnan1990]; not [0, 1] or [A-B]"
    keys = [k for c in CITATION.findall(text) for k in KEY.findall(c)]
    assert keys == ["Cao2011", "DK2003", "Byers1988", "BoydBalakrishnan1990"]


def test_one_spelling_per_key():
    cited = set(_cited())
    assert "TY1996" not in cited  # [TitsYang1996] is the key
    refs = (ROOT / "docs" / "references.md").read_text()
    # the benchmark is the Journal of Vibration and Control article (a garbled citation to another journal circulates)
    dk = " ".join(refs.split("**[DK2003]**")[1].split("- **[")[0].split())
    for part in ("J. Dzielski, A. Kurdila", '"A benchmark control problem for supercavitating vehicles and an initial '
                 'investigation of solutions"', "*Journal of Vibration and Control* 9(7)", "791-804", "2003",
                 "doi:10.1177/1077546303009007004"):
        assert part in dk, part
