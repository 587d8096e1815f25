"""Edge cases of input and output: each test names the behaviour it pins down."""
from pathlib import Path


from spacerobot.study.run import main as run_main

ROOT = Path(__file__).resolve().parents[1]


def run_cli(capsys, *args):
    code = run_main([str(a) for a in args])
    return code, capsys.readouterr().err


def write(folder: Path, text: str, name: str = "cfg.toml") -> Path:
    p = folder / name
    p.write_text(text)
    return p


def md_rows(path: Path) -> dict:
    """``{case: what}`` of the comparison table of ``path`` (comparison.md)."""
    rows = {}
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if line.startswith("| ") and cells[0] not in ("case", "---"):
            rows[cells[0]] = cells[1]
    return rows


def test_title_says_saturated_only_when_a_sample_reached_u_max(tmp_path, capsys):
    cfg = write(tmp_path, "[sim]\nT = 0.5\n[output]\nfigures = false\n"
                          "[cases.wide.actuator]\nu_max = [1e6, 1e6, 1e6]\n"
                          "[cases.tight.actuator]\nu_max = [1.0, 1.0, 1.0]\n")
    code, err = run_cli(capsys, cfg, "--out", tmp_path / "out", "--quiet")
    assert code == 0, err
    assert md_rows(tmp_path / "out" / "comparison.md") == {
        "wide": "NFTSM + ADC (ε = 0.5), paper RNS planner",
        "tight": "NFTSM + ADC (ε = 0.5), paper RNS planner, saturated",
    }
