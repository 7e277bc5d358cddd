"""The YAML loader on libyaml's parser reads what the pure-Python one reads, and refuses
what it refuses (issue 12: the catalogue took longer to parse than a calibration)."""
import pytest

from modular_pkm.description.modules import configs_dir, library_dir
from modular_pkm.io import safe_yaml
from modular_pkm.support.errors import UserError

pytestmark = pytest.mark.skipif(safe_yaml.CParser is None, reason="PyYAML without libyaml")

NESTED_ALIASES = "".join(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}' if i else 'a'] * 9)}]\n" for i in range(6))

HOSTILE = [
    "a: \x00\n", "a: b\x07\n", "a: [" * 5000, "a: 1\na: 2\n", "{a: 1, a: 2}",
    "a: !!python/object/apply:os.system ['true']\n", "a: *nope\n", "- &a [*a]\n",
    "key: 'unterminated\n", "a: 1\n---\nb: 2\n", NESTED_ALIASES, "a: \x85b\n", "? [a]\n: 1\n",
    "[" * 100_000 + "]" * 100_000, "x: \ud800\n",
]


def _load(loader, text):
    old = safe_yaml.LOADER
    safe_yaml.LOADER = loader
    try:
        return safe_yaml.load_yaml_text(text, "f.yaml")
    finally:
        safe_yaml.LOADER = old


def test_the_fast_loader_is_the_default():
    assert safe_yaml.LOADER is safe_yaml.FastDataLoader


@pytest.mark.parametrize("path", [library_dir() / "catalogue.yaml", *sorted(configs_dir().glob("*.yaml"))],
                         ids=lambda p: p.name)
def test_shipped_files_read_the_same(path):
    text = path.read_text()
    assert _load(safe_yaml.FastDataLoader, text) == _load(safe_yaml.DataLoader, text)


@pytest.mark.parametrize("text", HOSTILE, ids=range(len(HOSTILE)))
def test_hostile_documents_are_refused_by_both(text):
    errors = []
    for loader in (safe_yaml.DataLoader, safe_yaml.FastDataLoader):
        with pytest.raises(UserError, match=r"^f\.yaml: ") as exc:
            _load(loader, text)
        errors.append(str(exc.value))
    if not text.startswith("[[["):   # libyaml stops at its own nesting limit first
        assert errors[0].split(" at line")[0] == errors[1].split(" at line")[0]


def test_aliases_duplicates_and_depth_limits_hold_on_the_fast_loader():
    assert _load(safe_yaml.FastDataLoader, "a: &x [1, 2]\nb: *x\n") == {"a": [1, 2], "b": [1, 2]}
    with pytest.raises(UserError, match="billion laughs"):
        _load(safe_yaml.FastDataLoader, NESTED_ALIASES)
    with pytest.raises(UserError, match="duplicate key 'a' at line 2"):
        _load(safe_yaml.FastDataLoader, "a: 1\na: 2\n")
    with pytest.raises(UserError, match="nested deeper than 50 levels"):
        _load(safe_yaml.FastDataLoader, "a: [" * 60)


def test_a_large_tree_without_aliases_is_still_refused():
    text = "[" + ",".join(["a"] * safe_yaml.MAX_NODES) + "]"      # MAX_NODES + 1 values
    for loader in (safe_yaml.DataLoader, safe_yaml.FastDataLoader):
        with pytest.raises(UserError, match="more than 100000 values"):
            _load(loader, text)
    assert len(_load(safe_yaml.FastDataLoader, "[" + ",".join(["a"] * (safe_yaml.MAX_NODES - 1)) + "]")) \
        == safe_yaml.MAX_NODES - 1


@pytest.mark.parametrize("data", [
    {"name": "robot é ünïcode 🤖", "long": "a" * 200, "l": [1.0, -0.0, 1e-300, float("inf"), 3]},
    {"s": "line1\nline2", "t": "  lead", "u": "a: b", "v": "#c", "w": "'q'", "e": "", "n": None, "k": "yes"},
    {"deep": [[1, [2, [3, {"a": [4.5] * 40}]]]], "joints": [f"leg_{i}_joint" for i in range(40)]},
])
def test_dump_yaml_writes_what_safe_dump_writes(data):
    import yaml

    for kw in ({"sort_keys": False, "default_flow_style": None}, {"sort_keys": False, "width": 120}):
        assert safe_yaml.dump_yaml(data, **kw) == yaml.safe_dump(data, **kw)


def test_written_sidecar_is_what_safe_dump_writes(paper_robot):
    import yaml

    from modular_pkm.io.sidecar import dump_sidecar, read_sidecar

    side = read_sidecar(paper_robot.urdf_path)
    assert dump_sidecar(side, "x").split("\n", 2)[2] == yaml.safe_dump(side, sort_keys=False, default_flow_style=None)
