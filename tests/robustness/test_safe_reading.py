"""Files are read safely: no pickle, no eval/exec, YAML only safe-loaded — checked over the source text of
every module in src/lasertherm (and a behavioural check that a YAML tag cannot construct an object)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from lasertherm.errors import InputError
from lasertherm.io.files import load_yaml

SRC = Path(__file__).resolve().parents[2] / "src" / "lasertherm"

FORBIDDEN = {
    "pickle / marshal / shelve": re.compile(r"\b(c?pickle|marshal|shelve|dill|joblib)\b"),
    "eval / exec / compile of text": re.compile(r"(?<![\w.])(eval|exec|compile)\s*\("),
    "yaml.load without a safe loader": re.compile(r"yaml\.load\((?![^)]*Safe)"),
    "unsafe YAML loaders": re.compile(r"unsafe_load|full_load|FullLoader|UnsafeLoader|Loader=yaml\.Loader"),
    "numpy pickles": re.compile(r"allow_pickle\s*=\s*True"),
    "shell commands": re.compile(r"shell\s*=\s*True|os\.system\(|os\.popen\("),
    "dynamic imports of read text": re.compile(r"__import__\("),
}


def _sources() -> list[Path]:
    files = sorted(SRC.rglob("*.py"))
    assert len(files) > 20, f"expected the lasertherm sources under {SRC}"
    return files


def _strip_comments_and_docstrings(text: str) -> str:
    text = re.sub(r'"""[\s\S]*?"""', '""', text)
    text = re.sub(r"'''[\s\S]*?'''", "''", text)
    return "\n".join(line.split("#", 1)[0] for line in text.splitlines())


@pytest.mark.parametrize("rule", sorted(FORBIDDEN))
def test_no_unsafe_reading_in_src(rule: str) -> None:
    pattern = FORBIDDEN[rule]
    hits = []
    for f in _sources():
        code = _strip_comments_and_docstrings(f.read_text(encoding="utf-8"))
        for no, line in enumerate(code.splitlines(), start=1):
            if pattern.search(line):
                hits.append(f"{f.relative_to(SRC)}:{no}: {line.strip()}")
    assert not hits, f"{rule}:\n" + "\n".join(hits)


def test_the_grep_catches_what_it_should() -> None:
    """The patterns themselves find the unsafe calls (a grep that matches nothing proves nothing)."""
    samples = {
        "pickle / marshal / shelve": "import pickle",
        "eval / exec / compile of text": "x = eval(text)",
        "yaml.load without a safe loader": "yaml.load(fh, Loader=yaml.Loader)",
        "unsafe YAML loaders": "yaml.unsafe_load(fh)",
        "numpy pickles": "np.load(p, allow_pickle=True)",
        "shell commands": "subprocess.run(cmd, shell=True)",
        "dynamic imports of read text": "__import__(name)",
    }
    for rule, line in samples.items():
        assert FORBIDDEN[rule].search(line), rule
    assert not FORBIDDEN["yaml.load without a safe loader"].search("yaml.load(fh, Loader=yaml.SafeLoader)")
    assert not FORBIDDEN["eval / exec / compile of text"].search("model.evaluate(x); re.compile(p)")


def test_yaml_tags_construct_nothing(tmp_path: Path) -> None:
    marker = tmp_path / "created"
    p = tmp_path / "evil.yaml"
    p.write_text(
        f"a: !!python/object/apply:pathlib.Path.touch [!!python/object/apply:pathlib.Path ['{marker}']]\n"
    )
    with pytest.raises(InputError, match="not valid YAML"):
        load_yaml(p)
    assert not marker.exists()
