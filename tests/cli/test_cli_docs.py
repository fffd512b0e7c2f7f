"""The examples of docs/cli.md run: every line of its ```bash blocks is a `vgt` command run
through vgtcli.main from a folder that sees the repository's studies/ (``> FILE`` writes its
output there; ``# exit 2`` marks a line that must fail with one line); the files the page says
are written are there, and the README's commands parse."""

import re
import shlex
from pathlib import Path

import pytest

from vgtcli import main

from repo import ROOT


def bash_lines(page: Path) -> list[str]:
    text = page.read_text(encoding="utf-8")
    out = []
    for block in re.findall(r"^```bash\n(.*?)^```", text, flags=re.S | re.M):
        out += [line for line in block.splitlines() if line.strip()]
    return out


def run_line(line: str, capsys) -> tuple[int, str, str]:
    expect_fail = "# exit 2" in line
    words = shlex.split(line.split("#")[0] if expect_fail else line)
    target = None
    if ">" in words:
        k = words.index(">")
        words, target = words[:k], words[k + 1]
    assert words[0] == "vgt", line
    code = main(words[1:])
    out, err = capsys.readouterr()
    if target is not None:
        Path(target).write_text(out)
    assert code == (2 if expect_fail else 0), f"{line}\n{err}"
    if expect_fail:
        assert err.count("\n") == 1 and "vgt: error:" in err
    return code, out, err


def test_cli_page_examples_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "studies").symlink_to(ROOT / "studies")
    (tmp_path / "runs").mkdir()
    lines = bash_lines(ROOT / "docs" / "cli.md")
    assert len(lines) >= 15
    outputs = [run_line(line, capsys) for line in lines]
    assert "out of reach: the assembly stops at a1 = " in outputs[-2][2]
    # the sign-off excerpt the page shows is the output of the command before it
    page = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    excerpt = re.search(r"^<!-- sign-off output -->\n```text\n(.*?)^```", page,
                        flags=re.S | re.M).group(1).splitlines()
    signoff = outputs[lines.index("vgt correct studies/models/mast6.toml --case tip_x "
                                  "--links L2a,D3b")][1].splitlines()
    assert set(excerpt) <= set(signoff)
    assert "is out of reach: along the straight line" in outputs[-1][2]
    for name in ("vgt4.vtu", "warren8_opensees.py", "fig7_a1_09.vtu", "model.schema.json",
                 "fig4_export/best_u2.vtu", "fig4_export/best_u2_opensees.py",
                 "fig4_no_b5/inputs/paper_fig4.toml", "fig4_no_b5/coordinates.csv"):
        assert (tmp_path / "runs" / name).is_file(), name


@pytest.mark.parametrize("page", ["README.md", "docs/model-format.md", "docs/study-format.md"])
def test_pages_name_only_existing_vgt_flags(page):
    """Every `vgt COMMAND --flag` a page shows is a flag of that command."""
    from vgtcli.main import build_parser
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    text = (ROOT / page).read_text(encoding="utf-8")
    for command, rest in re.findall(r"vgt (\w+)((?: [^\n`|]*)?)", text):
        if command not in sub.choices:
            continue
        flags = {o for a in sub.choices[command]._actions for o in a.option_strings}
        for flag in re.findall(r"(?<![\w-])(--[a-z][a-z-]*)", rest):
            assert flag in flags, f"{page}: vgt {command} {flag}"
