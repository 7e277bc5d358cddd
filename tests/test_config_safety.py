"""A configuration is data, never code (issue 9, configuration side).

Every hostile payload of the issue goes through `generate` (the CLI and the API):
it must give one line naming the file and the key, exit status 2, leave nothing
behind and never reach xacro's evaluator. A property test mutates the shipped
configurations at random.
"""
import copy
import errno
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import SHIPPED_CONFIGS, cli_process, cli_run, one_error_line
from modular_pkm.description.assembly import load_config, robot_name_from_stem, urdf_names
from modular_pkm.description.modules import RESERVED_NAMES, configs_dir
from modular_pkm.design.generate import generate
from modular_pkm.support.errors import ConfigError, UserError

PAPER = yaml.safe_load((configs_dir() / "paper_rrrs.yaml").read_text())


def _explicit(cfg: dict) -> dict:
    """The config with one explicit `modules` list per leg (so legs can differ)."""
    a = load_config(configs_dir() / "paper_rrrs.yaml")
    cfg = copy.deepcopy(cfg)
    template = cfg.pop("leg_template")
    cfg.pop("mounts")
    cfg["legs"] = [{"name": leg.name, "mount": {"xyz": list(leg.mount.xyz), "rpy": list(leg.mount.rpy)},
                    "modules": copy.deepcopy(template)} for leg in a.legs]
    return cfg


def _fails_cleanly(tmp_path, cfg_text: str, *expected, name: str = "bad.yaml"):
    """generate CFG -o OUT: exit 2, one line with the file and every `expected` piece, OUT empty."""
    cfg = tmp_path / name
    cfg.write_text(cfg_text)
    out = tmp_path / "out"
    line = one_error_line(cli_run("generate", cfg, "-o", out), str(cfg), *expected, alone_on="output")
    assert not out.exists() or not any(out.rglob("*"))
    return line


# ---- names are never code ----------------------------------------------------------------

def test_robot_name_expression_is_refused_not_evaluated(tmp_path):
    cfg = dict(PAPER, name="r${6*7}")
    line = _fails_cleanly(tmp_path, yaml.safe_dump(cfg), ": name: 'r${6*7}' is not a valid name")
    assert "r42" not in line


def test_load_yaml_payload_in_a_module_name(tmp_path):
    secret = tmp_path / "secret.yaml"
    secret.write_text("SECRET_VALUE_123\n")
    cfg = copy.deepcopy(PAPER)
    cfg["leg_template"][2]["name"] = f"${{xacro.load_yaml('{secret}')}}"
    line = _fails_cleanly(tmp_path, yaml.safe_dump(cfg), "leg_template[2].name:", "not a valid name")
    assert "SECRET_VALUE_123" not in line


def test_python_namespace_shell_payload_runs_nothing(tmp_path):
    marker = tmp_path / "MARKER"
    cfg = _explicit(PAPER)
    cfg["legs"][1]["modules"][3]["name"] = (
        "${[c for c in python.type(0).mro()[-1].__subclasses__() if c.__name__ == 'Popen'][0]"
        f"(['touch', '{marker}'])}}")
    cfg["legs"][2]["name"] = f"$(eval __import__('os').system('touch {marker}'))"
    _fails_cleanly(tmp_path, yaml.safe_dump(cfg), "legs[1].modules[3].name:", "not a valid name")
    assert not marker.exists()


def test_quote_cannot_break_out_of_an_attribute(tmp_path):
    cfg = copy.deepcopy(PAPER)
    cfg["leg_template"][0]["name"] = 'q" /><xacro:include filename="/etc/passwd"/><x a="'
    _fails_cleanly(tmp_path, yaml.safe_dump(cfg), "leg_template[0].name:", "not a valid name")


def test_substitution_args_are_refused(tmp_path):
    cfg = _explicit(PAPER)
    cfg["legs"][0]["name"] = "$(env HOME)"
    _fails_cleanly(tmp_path, yaml.safe_dump(cfg), "legs[0].name: '$(env HOME)' is not a valid name")


def test_catalogue_model_name_is_a_name_too(tmp_path):
    cfg = copy.deepcopy(PAPER)
    cfg["leg_template"][0]["model"] = "${6*7}"
    _fails_cleanly(tmp_path, yaml.safe_dump(cfg), "leg_template[0].model:", "not a valid name")


@pytest.mark.parametrize("value, problem", [("", "empty name"), (5, "expected a name, got 5"),
                                            (True, "expected a name, got True"),
                                            ("x" * 65, "not a valid name")])
def test_empty_and_non_text_names(tmp_path, value, problem):
    cfg = copy.deepcopy(PAPER)
    cfg["name"] = value
    _fails_cleanly(tmp_path, yaml.safe_dump(cfg), ": name: ", problem)


def test_file_stem_becomes_a_name_only_if_it_is_one(tmp_path):
    cfg = {k: v for k, v in PAPER.items() if k != "name"}
    _fails_cleanly(tmp_path, yaml.safe_dump(cfg), "name (missing, so taken from the file name)",
                   "'r${6*7}' is not a valid name", name="r${6*7}.yaml")
    ok = tmp_path / "fine_name.yaml"
    ok.write_text(yaml.safe_dump(cfg))
    assert load_config(ok).name == "fine_name"


def test_new_sanitises_the_file_stem(tmp_path):
    assert robot_name_from_stem("r${6*7}") == "r__6_7_"
    assert robot_name_from_stem("2nd robot") == "r_2nd_robot"
    target = tmp_path / "r${6*7}.yaml"
    res = cli_run("new", target, "--legs", "RRR", "--no-check")
    assert res.exit_code == 0, res.output
    cfg = yaml.safe_load(target.read_text())
    assert cfg["name"] == "r__6_7_"
    out = tmp_path / "out"
    assert cli_run("generate", target, "-o", out).exit_code == 0
    assert '<robot name="r__6_7_">' in (out / "robot.urdf").read_text()


# ---- numbers are finite and physical ----------------------------------------------------

@pytest.mark.parametrize("key, value, expected", [
    ("length", 1e300, "leg_template[1].length: 1e+300 is outside the accepted range [0.0001, 10] m"),
    ("length", float("inf"), "leg_template[1].length: expected a finite number"),
    ("length", float("nan"), "leg_template[1].length: expected a finite number"),
    ("length", -0.3, "is outside the accepted range"),
    ("rpy_deg", [0, -90, 1e9], "leg_template[1].rpy_deg: 1000000000.0 is outside"),
])
def test_numbers_out_of_range(tmp_path, key, value, expected):
    cfg = copy.deepcopy(PAPER)
    cfg["leg_template"][1][key] = value
    _fails_cleanly(tmp_path, yaml.safe_dump(cfg), expected)


def test_huge_radius_and_position(tmp_path):
    cfg = copy.deepcopy(PAPER)
    cfg["base"]["radius"] = 1e6
    _fails_cleanly(tmp_path, yaml.safe_dump(cfg), "base.radius: 1000000.0 is outside")
    cfg = copy.deepcopy(PAPER)
    cfg["leg_template"][0]["xyz"] = [1e20, 0, 0]
    _fails_cleanly(tmp_path, yaml.safe_dump(cfg), "leg_template[0].xyz: 1e+20 is outside")


# ---- names that clash with generated link/joint names ----------------------------------

@pytest.mark.parametrize("module_name, clash", [
    ("base", "'base', which"), ("platform", "'platform', which"), ("anchor1", "'anchor1', which"),
    ("universe", "'universe', which Pinocchio"), ("leg1_mount", "'leg1_mount', which"),
])
def test_module_named_like_a_robot_part(tmp_path, module_name, clash):
    cfg = _explicit(PAPER)
    cfg["legs"][0]["modules"][1]["name"] = module_name   # a tube
    _fails_cleanly(tmp_path, yaml.safe_dump(cfg), "legs[0].modules[1].name", clash)


def test_t_and_t_end_clash(tmp_path):
    cfg = _explicit(PAPER)
    cfg["legs"][0]["modules"][1]["name"] = "t"        # tube t makes t_end
    cfg["legs"][0]["modules"][4]["name"] = "t_end"    # tube t_end makes t_end too
    _fails_cleanly(tmp_path, yaml.safe_dump(cfg), "legs[0].modules[4].name", "'t_end'",
                   "legs[0].modules[1].name")


def test_duplicate_module_names_across_legs(tmp_path):
    cfg = _explicit(PAPER)
    cfg["legs"][0]["modules"][0]["name"] = "drive"
    cfg["legs"][2]["modules"][0]["name"] = "drive"
    _fails_cleanly(tmp_path, yaml.safe_dump(cfg), "legs[2].modules[0].name", "'drive", "legs[0].modules[0].name")
    cfg = copy.deepcopy(PAPER)
    cfg["leg_template"][0]["name"] = "drive"    # one template name, three legs
    _fails_cleanly(tmp_path, yaml.safe_dump(cfg), "leg_template[0].name", "(leg leg2")


EVERY_MODULE = dict(PAPER, name="every_module", leg_template=[
    {"module": "rotary_actuator", "model": "PR110", "xyz": [0.09, 0, 0], "rpy_deg": [0, 90, 0]},
    {"module": "flange", "thickness": 0.01, "clock": 0.2},
    {"module": "linear_actuator", "stroke": 0.2},
    {"module": "elbow", "length1": 0.1, "length2": 0.1, "angle": 0.5},
    {"module": "linear_guide", "stroke": 0.1},
    {"module": "rotary_joint"},
    {"module": "tube", "length": 0.2},
    {"module": "pivot_joint"},
    {"module": "spherical_joint"},
])


def test_predicted_urdf_names_are_the_generated_ones(tmp_path):
    """Every module type's `makes` list is what its macro really creates."""
    from lxml import etree

    from modular_pkm.description.modules import MODULE_TYPES

    cfg = tmp_path / "every_module.yaml"
    cfg.write_text(yaml.safe_dump(EVERY_MODULE))
    assembly = load_config(cfg)
    assert {m.mtype.name for m in assembly.legs[0].modules} == set(MODULE_TYPES)
    tree = etree.parse(str(generate(cfg, tmp_path / "out")["urdf"]))
    made = [el.get("name") for el in tree.getroot() if el.tag in ("link", "joint")]
    assert len(made) == len(set(made))
    assert set(made) == set(urdf_names(assembly)) - set(RESERVED_NAMES)


# ---- YAML: bounded aliases, size limit, one line -----------------------------------------

def _billion_laughs() -> str:
    text = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    letters = "abcdefghi"
    for prev, cur in zip(letters, letters[1:]):
        text += f"{cur}: &{cur} [" + ", ".join([f"*{prev}"] * 9) + "]\n"
    return text + "name: *i\n"


def test_alias_bomb_fails_fast(tmp_path):
    t0 = time.perf_counter()
    _fails_cleanly(tmp_path, _billion_laughs(), "aliases expand to more than")
    assert time.perf_counter() - t0 < 5.0


def test_alias_bomb_in_a_sidecar_and_a_catalogue(tmp_path, paper_urdf):
    (tmp_path / "r.urdf").write_text(paper_urdf.read_text())
    (tmp_path / "r.yaml").write_text(_billion_laughs())
    one_error_line(cli_run("info", tmp_path / "r.urdf"), f"{tmp_path / 'r.yaml'}: its aliases expand", alone_on="output")
    (tmp_path / "cat.yaml").write_text(_billion_laughs())
    one_error_line(cli_run("enumerate", "--catalogue", tmp_path / "cat.yaml"), "cat.yaml: its aliases expand")


def test_plain_aliases_are_still_fine(tmp_path):
    """yaml.safe_dump writes aliases for a shared list: such a file still loads."""
    cfg = _explicit(PAPER)
    shared = cfg["legs"][0]["modules"]
    for leg in cfg["legs"]:
        leg["modules"] = shared
    text = yaml.safe_dump(cfg)
    assert "*id" in text
    p = tmp_path / "aliased.yaml"
    p.write_text(text)
    assert len(load_config(p).legs) == 3


@pytest.mark.parametrize("text, problem", [
    ("name: a\nname: b\n", "duplicate key 'name' at line 2"),
    ("a: &a [1, *a]\n", "refers to the list or mapping that contains it"),
    ("x: " + "[" * 80 + "]" * 80 + "\n", "nested deeper than 50 levels"),
    ("name: !!python/object/apply:os.system ['true']\n", "tags that build objects (!!python/...) are not accepted at line 1"),
    ("# big\n" + "x: 1\n" * 300_000, "larger than 1000000 bytes"),
])
def test_yaml_limits(tmp_path, text, problem):
    _fails_cleanly(tmp_path, text, problem)


def test_fifo_config_does_not_block(tmp_path):
    fifo = tmp_path / "c.yaml"
    os.mkfifo(fifo)
    one_error_line(cli_run("generate", fifo, "-o", tmp_path / "o"), "not a regular file")


@pytest.mark.parametrize("edit, problem", [
    (lambda s: s.update(closed_loop=[1, 2, 3]), "closed_loop[0] is 1"),
    (lambda s: s["platform"].update(link=5), "platform.link: expected a name, got 5"),
    (lambda s: s["legs"][0].update(joints=[1, 2]), "legs[0].joints: expected names"),
    (lambda s: s.update(type="3D"), "one entry per closed_loop pair"),
    (lambda s: s["closed_loop"].__setitem__(0, "\n"), "closed_loop[0] is '\\n'"),   # found by hypothesis
    (lambda s: s["platform"].update(link="a\nb"), "platform.link: expected a name, got 'a\\nb'"),
])
def test_sidecar_types(tmp_path, paper_urdf, edit, problem):
    side = yaml.safe_load(paper_urdf.with_suffix(".yaml").read_text())
    edit(side)
    (tmp_path / "r.urdf").write_text(paper_urdf.read_text())
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(side))
    one_error_line(cli_run("info", tmp_path / "r.urdf"), f"{tmp_path / 'r.yaml'}: ", problem, alone_on="output")


# ---- messages and C++ noise --------------------------------------------------------------

def test_urdfdom_lines_do_not_leak(tmp_path, paper_urdf):
    """A URDF urdfdom half-parses (a non-number inertia): one line of ours, no C++ lines."""
    text = paper_urdf.read_text()
    (tmp_path / "r.urdf").write_text(text.replace('ixx="', 'ixx="abc', 1))
    (tmp_path / "r.yaml").write_text(paper_urdf.with_suffix(".yaml").read_text())
    proc = cli_process("info", tmp_path / "r.urdf")
    assert proc.exit_code == 2
    assert proc.stderr.strip().splitlines() == [
        f"modular-pkm: error: {tmp_path / 'r.urdf'}: urdfdom cannot read it: "
        "Inertial: inertia element ixx is not a valid double (and 1 more errors)"], proc.stderr
    assert "link.cpp" not in proc.stderr


def test_generate_checks_the_robot_before_writing(tmp_path, monkeypatch):
    """If the generated robot does not load, the message names the config and nothing is written."""
    import modular_pkm.design.generate as generate_mod

    def reject(path):
        raise UserError(f"{path}: Pinocchio cannot read it (simulated)")

    monkeypatch.setattr(generate_mod, "read_tree", reject)
    with pytest.raises(ConfigError) as exc:
        generate(configs_dir() / "paper_rrrs.yaml", tmp_path / "out")
    assert str(exc.value).startswith(f"{configs_dir() / 'paper_rrrs.yaml'}: the generated robot does not load: "
                                     "robot.urdf: Pinocchio cannot read it")
    assert "modular-pkm-generate" not in str(exc.value)     # no scratch path in the message
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("fail_at", ["write", "rename"])
def test_generate_disk_full_leaves_nothing_new(tmp_path, monkeypatch, fail_at):
    out = tmp_path / "out"
    generate(configs_dir() / "prrs.yaml", out, find_home=False)     # (its home search: 3 s, beside the point)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    calls = {"n": 0}
    real = os.fsync if fail_at == "write" else os.replace

    def flaky(*args):
        calls["n"] += 1
        if calls["n"] == 4:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(*args)

    monkeypatch.setattr(os, "fsync" if fail_at == "write" else "replace", flaky)
    with pytest.raises(UserError, match="No space left on device"):
        generate(configs_dir() / "paper_rrrs.yaml", out)
    monkeypatch.undo()
    after = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before       # the PRRS robot, whole; no temp files


# ---- property: mutated configurations ----------------------------------------------------

HOSTILE_TEXT = st.sampled_from([
    "", " ", "r${6*7}", "${'EVAL'+'UATED'}", "$(env B1_MARK)", "$(arg x)", 'a"b', "a'b", "<x/>", "a--b",
    "a b", "base", "platform", "anchor1", "leg1_q1", "leg2_end", "universe", "x" * 70, "é", "ok_name", "\n",
    "${xacro.load_yaml('/etc/hostname')}", "-->", "]]>", "&amp;", "rotary_actuator", "PR110", "tube",
])
VALUES = st.one_of(
    HOSTILE_TEXT,
    st.text(max_size=12),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e300, 1e-300, 10.0, 0.5, True, None]),
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=4),
    st.dictionaries(HOSTILE_TEXT, st.integers(), max_size=2),
)


def _paths(node, prefix=()):
    """Every key path of a nested dict/list."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _set(node, path, value):
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def _strings(node):
    if isinstance(node, str):
        yield node
    elif isinstance(node, dict):
        for k, v in node.items():
            yield from _strings(k)
            yield from _strings(v)
    elif isinstance(node, list):
        for v in node:
            yield from _strings(v)


OUTCOMES: list[str] = []


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_mutated_configs_never_run_code(tmp_path, monkeypatch, data):
    """Random mutations of shipped configs: a ConfigError (or another UserError), never a
    traceback; on an error nothing is written; on success no config text appears evaluated."""
    monkeypatch.setenv("B1_MARK", "ENV_LEAKED")
    base = yaml.safe_load((configs_dir() / f"{data.draw(st.sampled_from(SHIPPED_CONFIGS))}.yaml").read_text())
    cfg = copy.deepcopy(base)
    for _ in range(data.draw(st.integers(0, 3))):  # 0: the shipped config itself
        paths = [p for p in _paths(cfg) if p]
        path = data.draw(st.sampled_from(paths))
        if data.draw(st.booleans()) and isinstance(path[-1], str):   # sometimes rename the key instead
            parent = cfg
            for k in path[:-1]:
                parent = parent[k]
            parent[data.draw(HOSTILE_TEXT)] = parent.pop(path[-1])
        else:
            _set(cfg, path, data.draw(VALUES))
    case = Path(tempfile.mkdtemp(dir=tmp_path))
    cfg_path = case / "cfg.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg, allow_unicode=True))
    out = case / "out"
    try:
        paths = generate(cfg_path, out, find_home=False)     # the home search (up to seconds) is beside the point
        OUTCOMES.append("ok")
    except UserError as exc:
        OUTCOMES.append(type(exc).__name__)
        assert "\n" not in str(exc)
        assert not out.exists() or not any(out.rglob("*"))
        return
    text = paths["urdf"].read_text() + paths["sidecar"].read_text() + paths["xacro"].read_text()
    assert "EVALUATED" not in text and "ENV_LEAKED" not in text and "r42" not in text
    for s in _strings(cfg):
        if "${" in s or "$(" in s:
            assert s not in text     # never passed through either: it is not a valid name


def test_mutations_reached_both_outcomes():
    """The property above saw both refused and generated robots (it ran just before this one)."""
    if not OUTCOMES:
        pytest.skip("run together with test_mutated_configs_never_run_code")
    assert "ok" in OUTCOMES and len(set(OUTCOMES)) >= 2, OUTCOMES


@pytest.mark.parametrize("file_name", ["a--b-->x.yaml", "line\nbreak: 1.yaml", "x${6*7}$(env HOME).yaml"])
def test_hostile_file_name_only_reaches_comments_made_safe(tmp_path, file_name):
    """The config's file name goes into header comments of the xacro, URDF and sidecar: it must
    not end a comment, start a YAML key or be evaluated."""
    from lxml import etree

    cfg = tmp_path / file_name
    cfg.write_text((configs_dir() / "paper_rrrs.yaml").read_text())
    paths = generate(cfg, tmp_path / "out")
    for p in (paths["xacro"], paths["urdf"]):
        tree = etree.parse(str(p))            # well-formed: no comment was broken out of
        comments = [c.text for c in tree.xpath("//comment()")]
        assert any("generated by modular-pkm" in c for c in comments)
        assert all("--" not in c and "${" not in c and "$(" not in c for c in comments)
        assert "42" not in "".join(comments) and os.environ.get("HOME", "/root") not in "".join(comments)
    side = yaml.safe_load(paths["sidecar"].read_text())
    assert {"name", "closed_loop", "type", "name_mot", "legs", "platform"} <= set(side)
    assert "break" not in side      # the file name's second line did not become a YAML key
    assert paths["sidecar"].read_text().startswith("# generated by modular-pkm from ")
    assert load_config(cfg).name == "paper_rrrs"


def test_xacro_document_is_built_as_xml_not_pasted():
    """Defence in depth: even a name that skipped validation stays inside its attribute."""
    import dataclasses

    from lxml import etree

    from modular_pkm.description.assembly import XACRO_NS, to_xacro

    hostile = 'r" /><xacro:include filename="/etc/passwd"/><x a="'
    a = dataclasses.replace(load_config(configs_dir() / "paper_rrrs.yaml"), name=hostile)
    root = etree.fromstring(to_xacro(a).encode())
    assert root.get("name") == hostile
    includes = [el.get("filename") for el in root.iter(f"{{{XACRO_NS}}}include")]
    assert includes and all(f.startswith("urdf_modules/") for f in includes)


def test_concurrent_generates_leave_one_whole_set(tmp_path):
    """Two runs into one folder at once: the URDF and the sidecar come from the same config."""
    from lxml import etree

    out = tmp_path / "out"
    code = ("import sys; from modular_pkm.design.generate import generate; from modular_pkm.description.modules import configs_dir\n"
            "for _ in range(2): generate(configs_dir() / (sys.argv[1] + '.yaml'), sys.argv[2], find_home=False)")
    procs = [subprocess.Popen([sys.executable, "-c", code, name, str(out)]) for name in ("paper_rrrs", "prrs")]
    assert [p.wait(timeout=300) for p in procs] == [0, 0]
    urdf_name = etree.parse(str(out / "robot.urdf")).getroot().get("name")
    assert yaml.safe_load((out / "robot.yaml").read_text())["name"] == urdf_name
    assert f'name="{urdf_name}"' in (out / "robot.urdf.xacro").read_text()
    assert not [p for p in out.rglob(".*")]      # no temp file left


def test_planted_symlink_is_not_followed(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    out = tmp_path / "out"
    out.mkdir()
    (out / "robot.urdf").symlink_to(victim)
    one_error_line(cli_run("generate", "paper_rrrs", "-o", out, "--force"), "robot.urdf: exists and is not a regular file")
    assert victim.read_text() == "keep me"
    assert sorted(p.name for p in out.iterdir()) == ["robot.urdf"]


YAML_PIECES = st.sampled_from(["a", ": ", "- ", "[", "]", "{", "}", ",", "&x ", "*x", "&y ", "*y", "\n", "  ",
                               "!!python/name:os.system", "!!binary ", "? ", "<<: ", "'", '"', "#", "|", ">",
                               "1e300", ".nan", "~", "%YAML 1.1\n", "---\n", "...\n", "\t", "\x00", "é"])


@settings(max_examples=300, deadline=None)
@given(st.lists(YAML_PIECES, max_size=40).map("".join))
def test_safe_loader_only_ever_raises_user_errors(text):
    from modular_pkm.io.safe_yaml import load_yaml_text

    try:
        load_yaml_text(text, "f.yaml", ConfigError)
    except ConfigError as exc:
        assert str(exc).startswith("f.yaml: ") and "\n" not in str(exc)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_mutated_sidecars_give_one_line_errors(tmp_path, paper_urdf, data):
    """A sidecar with a random value anywhere: the robot loads, or one UserError line naming a file."""
    from modular_pkm.kinematics import load_robot

    side = yaml.safe_load(paper_urdf.with_suffix(".yaml").read_text())
    path = data.draw(st.sampled_from([p for p in _paths(side) if p]))
    _set(side, path, data.draw(VALUES))
    case = Path(tempfile.mkdtemp(dir=tmp_path))
    (case / "r.urdf").write_bytes(paper_urdf.read_bytes())
    (case / "r.yaml").write_text(yaml.safe_dump(side, allow_unicode=True))
    try:
        load_robot(case / "r.urdf")
    except UserError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(str(case)), str(exc)
