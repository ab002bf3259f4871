"""``pygait plot``, ``pygait animate --html`` and ``pygait info`` through ``pygait.cli.main``."""

from __future__ import annotations

import json

import pytest

from pygait.cli import main

TRIAL = "gait10dof18musc-subject01"


@pytest.fixture(scope="module")
def result_file(shared_data, tmp_path_factory):
    from pygait.data import Trial
    from pygait.viz.replay import result_from_trial

    path = tmp_path_factory.mktemp("results") / "replay.npz"
    result_from_trial(Trial.load(shared_data / TRIAL)).save(path)
    return path


def _one_line_error(capsys, command: str) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"pygait {command}: error: "), err
    assert "\n" not in err and "Traceback" not in err, err
    return err


def test_plot_writes_figures(result_file, shared_data, tmp_path, capsys):
    out = tmp_path / "figs" / "nested"
    rc = main(["plot", str(result_file), "--trial", str(shared_data / TRIAL),
               "--out", str(out), "--format", "png,svg"])
    assert rc == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(f"{s}.{f}" for s in ("angles", "moments", "grf", "stick")
                           for f in ("png", "svg"))
    assert all((out / n).stat().st_size > 1000 for n in names)
    assert "wrote" in capsys.readouterr().out


def test_plot_compare_writes_variants(result_file, tmp_path):
    rc = main(["plot", str(result_file), "--out", str(tmp_path), "--compare", str(result_file)])
    assert rc == 0
    assert (tmp_path / "variants_angles.png").stat().st_size > 1000
    assert (tmp_path / "variants_moments.png").stat().st_size > 1000


def test_animate_html(result_file, shared_data, tmp_path, capsys):
    out = tmp_path / "walk.html"
    rc = main(["animate", str(result_file), "--html", str(out), "--trial",
               str(shared_data / TRIAL), "--fps", "20"])
    assert rc == 0
    text = out.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>") and "MeshCat.Viewer" in text
    assert f"wrote {out}" in capsys.readouterr().out


def test_info_prints_versions_and_model(shared_data, tmp_path, capsys):
    out = tmp_path / "info.json"
    assert main(["info", "--trial", str(shared_data / TRIAL), "--json", str(out)]) == 0
    info = json.loads(out.read_text())
    versions = info["versions"]
    for key in ("pygait", "python", "pinocchio", "casadi", "numpy", "scipy", "meshcat", "adam"):
        assert versions[key], key
    subject = info["subject"]
    assert subject["nq"] == subject["nv"] == 9
    assert subject["mass"] == pytest.approx(72.6)
    assert subject["model_mass"] == pytest.approx(72.6, rel=1e-6)
    assert set(subject["segments"]) == {"hat", "thigh", "shank", "foot"}
    for seg in subject["segments"].values():
        assert seg["mass"] > 0 and seg["length"] > 0
    assert info["compiled_models"]["cache"]  # where the compiled prediction models go
    threads = info["mpc_threads"]
    assert threads["cpus"] >= 1 and threads["threads"] == (2 if threads["cpus"] >= 2 else 1)
    printed = capsys.readouterr().out
    assert "pinocchio" in printed and "nq=9" in printed
    assert "compiled prediction models: compiler" in printed
    assert f"MPC candidate solves: {threads['threads']} thread(s)" in printed


def test_info_default_and_winter(tmp_path):
    assert main(["info"]) == 0
    out = tmp_path / "w.json"
    assert main(["info", "--mass", "60", "--height", "1.65", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["subject"]["mass"] == 60


@pytest.mark.parametrize("argv, command", [
    (["plot", "{missing}", "--out", "{tmp}/o"], "plot"),
    (["plot", "{bad}", "--out", "{tmp}/o"], "plot"),
    (["plot", "{result}", "--out", "{tmp}/o", "--format", "gif"], "plot"),
    (["plot", "{result}", "--out", "{tmp}/o", "--trial", "{tmp}/no-trial"], "plot"),
    (["plot", "{result}", "--out", "{file}"], "plot"),
    (["animate", "{missing}", "--html", "{tmp}/a.html"], "animate"),
    (["animate", "{bad}", "--html", "{tmp}/a.html"], "animate"),
    (["animate", "{result}", "--html", "{tmp}/no-dir/a.html"], "animate"),
    (["animate", "{result}", "--html", "{tmp}/a.png"], "animate"),
    (["info", "--mass", "60"], "info"),
    (["info", "--trial", "{tmp}/no-trial"], "info"),
])
def test_bad_input_exits_2(argv, command, result_file, tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a result")
    file = tmp_path / "file.txt"
    file.write_text("x")
    subs = {"missing": tmp_path / "missing.npz", "bad": bad, "result": result_file,
            "tmp": tmp_path, "file": file}
    args = [a.format(**subs) for a in argv]
    assert main(args) == 2
    _one_line_error(capsys, command)
    assert not (tmp_path / "a.html").exists()


def test_closed_stdout_pipe_exits_quietly(tmp_path):
    """``pygait info | head -1``: the reader leaves early; no traceback, exit 141."""
    import subprocess
    import sys

    # a command whose output overflows any pipe buffer, read for one line only
    code = ("import sys; from pygait import cli; import pygait.cli.info as info;"
            "info.run = lambda args: [print('x' * 100) for _ in range(100000)] and 0;"
            "sys.exit(cli.main(['info']))")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    proc.stdout.readline()
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 141
    assert "Traceback" not in err and "BrokenPipe" not in err


@pytest.mark.parametrize("argv", [["walk", "--steps", "abc"],
                                  ["study", "prosthesis", "--side", "middle", "--out", "x"],
                                  ["study"], ["sweep", "--no-such-option"]])
def test_argument_errors_are_one_line_and_exit_2(argv, capsys):
    """argparse's own errors follow the contract too: one line, exit code 2, no usage."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"pygait {argv[0]}: error: ")
    assert "usage:" not in err[0] and "Traceback" not in err[0]
