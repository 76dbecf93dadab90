import subprocess
import sys

from teleopit.cli import main


def test_help_lists_commands(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for cmd in ("demo", "data inspect", "train", "bench env", "teleop"):
        assert cmd in out


def test_data_inspect_exit_codes(tmp_path, capsys):
    from teleopit_envs.motion.synthetic import BUILTIN_DIR

    assert main(["data", "inspect", str(BUILTIN_DIR / "squat.npz")]) == 0
    assert "duration" in capsys.readouterr().out
    (tmp_path / "bad.csv").write_text("1,2,3\n4,5,6\n")
    assert main(["data", "inspect", str(tmp_path / "bad.csv")]) == 2
    assert "REFUSED" in capsys.readouterr().err


def test_console_script_runs():
    out = subprocess.run([sys.executable, "-m", "teleopit.cli", "--help"], capture_output=True, text=True, check=True)
    assert "usage: teleopit" in out.stdout


def test_cache_dir_respects_env(monkeypatch, tmp_path):
    from teleopit_envs.paths import cache_dir

    monkeypatch.setenv("TELEOPIT_CACHE", str(tmp_path / "c"))
    assert cache_dir("fk") == tmp_path / "c" / "fk" and (tmp_path / "c" / "fk").is_dir()
    monkeypatch.delenv("TELEOPIT_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert cache_dir() == tmp_path / "x" / "teleopit"
