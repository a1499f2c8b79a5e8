"""The one rule for a name (cbkit.model.name_problem), held by every reader that takes a
name (Python, a robot file, a URDF) and by every output that prints one."""

from __future__ import annotations

from importlib import resources

import pytest

import cbkit
from cbkit.converters.urdf import from_urdf
from cbkit.errors import CBKitError, ModelError, RobotFileError, URDFImportError
from cbkit.model import NAME_LENGTH, markdown_cell, name_problem
from cbkit.robotfile import robot_from_toml
from tests.helpers import cli, one_line_error

#: (name, what the rule says): C0, DEL, the C1 range (U+009B opens a terminal escape
#: sequence, U+0085 is a line break), separators, a bidi override, blanks
BAD = [
    ("", "must not be empty or blank"), ("   ", "must not be empty or blank"), ("\u00a0\u3000", "must not be empty"),
    ("a\x00b", "U+0000"), ("a\nb", "U+000A"), ("a\x1b[31m", "U+001B"), ("a\x7fb", "U+007F"), ("a\x80b", "U+0080"),
    ("a\x85b", "U+0085"), ("a\x9b31m", "U+009B"), ("a\x9fb", "U+009F"), ("a\u2028b", "U+2028"),
    ("a\u2029b", "U+2029"), ("a\u202eb", "U+202E"), ("a\u2066b", "U+2066"), ("x" * (NAME_LENGTH + 1), "at most 200"),
]
GOOD = ["j1", "ロボット", "a|b", "shoulder pan", "j-1.x_é", "x" * NAME_LENGTH, "a\u200db"]


@pytest.mark.parametrize("name, said", BAD)
def test_the_rule_refuses_a_bad_name_and_says_why(name, said):
    problem = name_problem(name)
    assert problem is not None and said in problem
    assert problem.isprintable()  # the message itself shows no raw control character


@pytest.mark.parametrize("name", GOOD)
def test_the_rule_takes_any_printable_text(name):
    assert name_problem(name) is None


def test_a_name_must_be_a_string():
    assert "must be a string" in name_problem(3)


@pytest.mark.parametrize("name, said", BAD)
def test_python_models_refuse_what_the_rule_refuses(name, said):
    for make in (lambda: cbkit.Joint(cbkit.JointType.R, name=name), lambda: cbkit.Link(mass=1.0, name=name),
                 lambda: cbkit.Frame(name=name, link=-1)):
        with pytest.raises(ModelError, match="name"):
            make()
    joint, link = cbkit.Joint(cbkit.JointType.R), cbkit.Link(mass=1.0)
    with pytest.raises(ModelError, match="name"):
        cbkit.Robot(name, (joint,), (link,))


def _toml(**names) -> str:
    text = (resources.files("cbkit.robots") / "cincinnati_t3.toml").read_text()
    for key, value in names.items():
        text = text.replace('type = "R"', f'type = "R"\n{key} = "{value}"', 1)
    return text


def _toml_string(name: str) -> str:
    return "".join(ch if ch.isalnum() and ord(ch) < 128 or ch in " -_.|" else f"\\u{ord(ch):04x}" for ch in name)


def _urdf(joint="j1", link="l1") -> str:
    def attr(s):
        return "".join(f"&#x{ord(ch):x};" if not (ch.isascii() and ch.isalnum()) else ch for ch in s)

    return (f'<robot name="r"><link name="base"/><link name="{attr(link)}"><inertial><mass value="1"/>'
            '<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" iyz="0" ixz="0"/></inertial></link>'
            f'<joint name="{attr(joint)}" type="revolute"><parent link="base"/><child link="{attr(link)}"/>'
            '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>')


@pytest.mark.parametrize("name, said", [b for b in BAD if "\x00" not in b[0]])  # XML has no NUL, not even as &#0;
def test_the_robot_file_and_the_urdf_reader_refuse_the_same_names(name, said):
    with pytest.raises(RobotFileError, match="joint 1, key 'name'") as err:
        robot_from_toml(_toml(name=_toml_string(name)), "t3.toml")
    assert said in str(err.value)
    with pytest.raises(RobotFileError, match="joint 1, key 'link'"):
        robot_from_toml(_toml(link=_toml_string(name)), "t3.toml")
    for kwargs in ({"joint": name}, {"link": name}):
        try:
            from_urdf(_urdf(**kwargs))
        except URDFImportError as exc:
            assert exc.one_line().isprintable()
        except CBKitError as exc:  # the URDF parser's own refusal (an empty name)
            assert exc.one_line().isprintable()
        else:
            pytest.fail(f"the URDF reader took the name {name!r} ({kwargs})")


@pytest.mark.parametrize("name", GOOD[:5])
def test_both_readers_take_a_good_name(name):
    assert name in robot_from_toml(_toml(link=_toml_string(name)), "t3.toml").link_names
    assert name in from_urdf(_urdf(joint=name)).joint_names


@pytest.mark.parametrize("char", ["\x9b", "\x85", "\x7f"])
def test_table_and_fk_never_print_a_raw_control_character(tmp_path, char):
    """Issue 31 item 17: `&#x9b;` in a URDF name was accepted and printed raw by table and fk."""
    path = tmp_path / "c1.urdf"
    path.write_text(_urdf(joint=f"j{char}1"))
    for command in (["table", path], ["fk", path, "0"]):
        result = cli(command)
        assert result.returncode == 2, (command, result.stdout, result.stderr)
        assert char not in result.stdout + result.stderr
        assert f"U+{ord(char):04X}" in result.stderr.strip().splitlines()[-1]


def test_a_markdown_cell_is_one_cell_on_one_line():
    assert markdown_cell("a|b") == "a\\|b"
    assert markdown_cell("arm\n| x |.urdf") == "arm\\n\\| x \\|.urdf"
    assert markdown_cell("C:\\x|y") == "C:\\\\x\\|y"
    assert "\n" not in markdown_cell("a\r\nb\rc") and "\x9b" not in markdown_cell("a\x9bb")


def test_a_file_name_with_a_bar_or_a_newline_keeps_the_many_files_table_one_row_a_file():
    """Issue 31 item 17: file names (unlike names) may hold `|` and line breaks."""
    import re

    from cbkit.validation.compare import many_markdown

    rows = [{"urdf": "a|b\nc.urdf", "pairs": {"cbkit vs pinocchio": "agree"}, "refused": {}, "agree": True},
            {"urdf": "x.urdf", "pairs": {}, "refused": {"cbkit": "x.urdf: joint 'a|b': bad"}, "agree": False}]
    table = [line for line in many_markdown(rows).splitlines() if line.startswith("|")]
    assert len(table) == 2 + len(rows)
    assert all(len(re.findall(r"(?<!\\)\|", line)) == 5 for line in table), table  # 4 columns each
    assert table[2].startswith("| a\\|b\\nc.urdf | agree |")


@pytest.mark.parametrize("tip", [None, "l1"])
def test_a_urdf_robot_name_with_a_control_character_is_refused_naming_the_file(tmp_path, tip):
    path = tmp_path / "r.urdf"
    path.write_text(_urdf().replace('<robot name="r">', '<robot name="r&#x9b;x">'))
    result = cli(["table", path] + (["--tip", tip] if tip else []))
    assert result.returncode == 2
    line = result.stderr.strip().splitlines()[-1]
    assert line.startswith(f"cbkit: error: {path}: name: holds a control character (U+009B at position 2)"), line
    assert "\x9b" not in result.stderr


@pytest.mark.parametrize("where, old, new, key", [
    ("robot", 'name = "Cincinnati Milacron T3"', 'name = ""', "key 'name': must not be empty"),
    ("robot", 'name = "Cincinnati Milacron T3"', 'name = "   "', "key 'name': must not be empty or blank"),
    ("robot", 'name = "Cincinnati Milacron T3"', 'name = "T3\\u0000x"', "key 'name': holds a control character (U+0000"),
    ("robot", 'name = "Cincinnati Milacron T3"', 'name = "T3\\nx"', "key 'name': holds a control character (U+000A"),
    ("robot", 'name = "Cincinnati Milacron T3"', 'name = "T3\\u001bx"', "key 'name': holds a control character (U+001B"),
    ("joint", 'type = "R"', 'type = "R"\nname = "j\\u0007"', "joint 1, key 'name': holds a control character (U+0007"),
    ("joint", 'type = "R"', 'type = "R"\nname = ""', "joint 1, key 'name': must not be empty"),
    ("joint", 'type = "R"', 'type = "R"\nlink = "l\\u0000"', "joint 1, key 'link': holds a control character"),
])
def test_names_empty_or_with_control_characters_are_refused_with_the_key(tmp_path, where, old, new, key):
    from importlib import resources

    text = (resources.files("cbkit.robots") / "cincinnati_t3.toml").read_text()  # the source tree's or a wheel's
    assert old in text
    path = tmp_path / "t3.toml"
    path.write_text(text.replace(old, new, 1))
    one_line_error(cli(["table", path]), "t3.toml", key)
    ok = tmp_path / "ok.toml"
    ok.write_text(text.replace('name = "Cincinnati Milacron T3"', 'name = "Cincinnati Milacron T3 — ロボット"', 1))
    assert cbkit.load_robot(str(ok)).name == "Cincinnati Milacron T3 — ロボット"  # any printable text is a name
