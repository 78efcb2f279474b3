"""Mend after a fuzz review of `training.ship` and `training.evaluate`'s options: bad input gets
one line naming the option (exit 2), and nothing is removed or written before the input is
checked. Each test was seen failing on the code before the mend. Every ship test works on a
copy of the shipped folder (`shipped` below), never on the package's own."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest

import mahru_gym.policies.loading as loading
import training.ship as ship
from training.evaluate import build_parser, check_outputs
from training.evaluate import main as evaluate_main

REAL_SHIPPED = loading.SHIPPED_DIR


def tree(folder: Path) -> dict[str, str]:
    """Every file under `folder` (hidden ones too) by relative path, with its SHA-256."""
    return {
        str(f.relative_to(folder)): hashlib.sha256(f.read_bytes()).hexdigest()
        for f in sorted(folder.rglob("*"))
        if f.is_file()
    }


@pytest.fixture
def shipped(tmp_path, monkeypatch) -> Path:
    """A copy of two shipped policies, deep in `tmp_path`, as the package's shipped folder."""
    d = tmp_path / "a" / "b" / "c" / "shipped"
    for name in ("default", "lean"):
        shutil.copytree(REAL_SHIPPED / name, d / name)
    monkeypatch.setattr(loading, "SHIPPED_DIR", d)
    monkeypatch.setattr(ship, "SHIPPED_DIR", d)
    return d


@pytest.fixture
def run(tmp_path) -> Path:
    """A source folder: the three policy files of the shipped `calm` (a plain network)."""
    src = tmp_path / "run"
    src.mkdir()
    for f in loading.FILES:
        shutil.copy2(REAL_SHIPPED / "calm" / f, src / f)
    return src


def refused(capsys, rc: int, *words: str) -> str:
    """Exit 2 with one line of error naming `words` (no traceback)."""
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for w in words:
        assert w in err, (w, err)
    return err


# 1 --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["", ".", "..", ".hidden", "../../../../x", "a/b", "ABS", " "])
def test_ship_name_must_be_a_plain_folder_name(shipped, run, tmp_path, capsys, name):
    """`--name ""` was the shipped folder itself: ship removed it (every shipped policy) and
    then failed with a traceback; `--name ../../../../x` wrote outside the package (exit 0)."""
    name = str(tmp_path / "abs") if name == "ABS" else name
    before = tree(tmp_path)
    refused(capsys, ship.main([str(run), "--name", name]), "--name", "plain folder name")
    assert tree(tmp_path) == before  # nothing removed or written, inside or outside


def test_ship_a_plain_name_with_dots_and_dashes_ships(shipped, run, capsys):
    assert ship.main([str(run), "--name", "v2.1-x_y"]) == 0
    assert json.loads(capsys.readouterr().out)["shipped"] == str(shipped / "v2.1-x_y")
    assert loading.load_policy("v2.1-x_y").env_id == "MahruWalkRobust-v0"


# 2 --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("option", "value", "words"),
    [
        ("--eval", "MISSING.json", ("--eval", "no such file")),
        ("--eval", "DIR", ("--eval", "a folder")),
        ("--eval", "BAD.json", ("--eval", "not a readable JSON file")),
        ("--eval", "LIST.json", ("--eval", "expected an evaluation object")),
        ("--plots", "FILE.png", ("--plots", "a file")),
        ("--plots", "MISSING", ("--plots", "no such folder")),
        ("--plots", "EMPTY", ("--plots", "no .png file")),
    ],
)
def test_ship_checks_eval_and_plots_before_it_touches_the_old_folder(
    shipped, run, tmp_path, capsys, option, value, words
):
    """`--eval /missing.json` emptied the shipped `default` first (then a FileNotFoundError;
    the half-written folder had no checksums.json); `--eval DIR` an IsADirectoryError;
    `--plots FILE` was silently ignored."""
    inputs = tmp_path / "inputs"
    (inputs / "DIR").mkdir(parents=True)
    (inputs / "EMPTY").mkdir()
    (inputs / "BAD.json").write_text("{not json")
    (inputs / "LIST.json").write_text("[1, 2]")
    (inputs / "FILE.png").write_bytes(b"\x89PNG")
    before = tree(tmp_path)
    rc = ship.main([str(run), "--name", "default", option, str(inputs / value)])
    refused(capsys, rc, *words)
    assert tree(tmp_path) == before
    loading.load_policy("default")  # still whole, its checksums checked


def test_a_failure_while_writing_leaves_the_old_shipped_folder(shipped, run, tmp_path, capsys):
    """The new folder is written beside the old one and swapped in only when complete: a
    failure part-way (here the checksums) leaves the old one whole and no half-written folder;
    a good ship then replaces it, evaluation and plots under its checksums."""
    ev = tmp_path / "eval.json"
    ev.write_text('{"controllers": {}, "x": NaN}')  # NaN as older evaluation files hold it
    plots = tmp_path / "plots"
    plots.mkdir()
    (plots / "push_survival.png").write_bytes(b"\x89PNG new")
    before = tree(shipped)

    def broken(folder):
        raise OSError(28, "No space left on device")

    with pytest.MonkeyPatch.context() as m:
        m.setattr(ship, "write_checksums", broken)
        rc = ship.main(
            [str(run), "--name", "default", "--replace", "--eval", str(ev), "--plots", str(plots)]
        )
    refused(capsys, rc, "No space left on device")
    assert tree(shipped) == before  # the old folder whole, nothing left beside it
    argv = [str(run), "--name", "default", "--eval", str(ev), "--plots", str(plots)]
    refused(capsys, ship.main(argv), "--name default: a shipped policy of that name exists")
    assert tree(shipped) == before  # refused before anything was written
    assert ship.main([*argv, "--replace"]) == 0
    assert sorted(p.name for p in shipped.iterdir()) == ["default", "lean"]
    new = shipped / "default"
    assert (new / "evaluation.json").read_bytes() == ev.read_bytes()
    assert (new / "push_survival.png").read_bytes() == b"\x89PNG new"
    assert not (new / "terrain_success.png").exists()  # the old folder's files are gone
    sums = json.loads((new / "checksums.json").read_text())
    assert set(sums) == {p.name for p in new.iterdir()} - {"checksums.json"}
    loading.load_policy("default")


# 3 --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("source", ["MISSING", "EMPTY"])
def test_ship_a_missing_or_empty_source_is_one_line_exit_2(shipped, tmp_path, capsys, source):
    """A PolicyError traceback and exit 1 before."""
    (tmp_path / "EMPTY").mkdir()
    before = tree(shipped)
    refused(capsys, ship.main([str(tmp_path / source), "--name", "default"]), str(tmp_path))
    assert tree(shipped) == before


# 4 --------------------------------------------------------------------------------------------
def test_evaluate_refuses_a_video_impulse_without_a_video(capsys, monkeypatch):
    """`--video-impulse 5` without `--video` was silently ignored."""

    def refuse(*args, **kwargs):
        raise AssertionError("loaded a policy")

    monkeypatch.setattr("training.evaluate.load_named", refuse)
    rc = evaluate_main(["--policy", "default", "--video-impulse", "5"])
    refused(capsys, rc, "--video-impulse", "--video ")
    rc = evaluate_main(["--policy", "default", "--video-direction", "right"])
    refused(capsys, rc, "--video-direction", "--video ")
    args = build_parser().parse_args(["--policy", "d", "--video", "x.mp4", "--video-impulse", "5"])
    check_outputs(args)
    assert args.video_impulse == 5.0


def test_the_video_push_defaults_to_what_the_policy_survived_in_this_run():
    """The --video push once defaulted to 20 N s to the left, beyond every shipped policy's
    90 %-success impulse there: the "push recovery" video of the README's command showed a
    fall. By default it is the policy's own 90 % impulse in that direction from the run's push
    part, else 10 N s."""
    from training.evaluate import VIDEO_IMPULSE_NS, video_impulse

    res = {"controllers": {"p": {"push_j90_ns": {"left": 12.2, "forward": 18.8}}}}
    assert video_impulse(res, "p", "left") == 12.2
    assert video_impulse(res, "p", "forward") == 18.8
    assert video_impulse(res, "p", "right") == VIDEO_IMPULSE_NS  # not measured
    assert video_impulse({"controllers": {"p": {}}}, "p", "left") == VIDEO_IMPULSE_NS
    args = build_parser().parse_args(["--policy", "default", "--video", "x.mp4"])
    check_outputs(args)
    assert args.video_impulse is None and args.video_direction is None


def test_the_package_shipped_folder_was_not_touched():
    assert loading.SHIPPED_DIR == REAL_SHIPPED
    assert {"default", "calm", "foothold", "lean", "robust_v1", "symmetric", "timing"} <= {
        p.name for p in REAL_SHIPPED.iterdir()
    }


def test_ctrl_c_ends_an_evaluation_with_one_message(tmp_path):
    """Ctrl-C (SIGINT to the process group) in the middle of a pool of trial workers: exit 130
    and one line, not a traceback from the parent and one from every worker."""
    import os
    import signal
    import subprocess
    import sys
    import threading
    import time

    cmd = [sys.executable, "-m", "training.evaluate", "--policy", "calm", "--parts", "push"]
    proc = subprocess.Popen(
        cmd,
        cwd=Path(__file__).resolve().parents[1],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    err: list[str] = []
    reader = threading.Thread(target=lambda: err.extend(iter(lambda: proc.stderr.read(1), "")))
    reader.start()
    try:
        deadline = time.time() + 300
        while "| 1/" not in "".join(err) and time.time() < deadline:  # a trial came back
            time.sleep(0.2)
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        reader.join(timeout=10)
    text = "".join(err)
    assert proc.returncode == 130, text[-2000:]
    assert "interrupted: the files reported above as written are whole" in text
    assert "Traceback" not in text, text[-2000:]


def test_ship_an_old_run_without_policy_json_writes_it_from_the_runs_config(
    shipped, tmp_path, capsys
):
    """`load_policy` derives such a run's env from its config in memory (it wrote a
    policy.json into the run); shipping copied that file and failed without it."""
    src = tmp_path / "legacy"
    shutil.copytree(REAL_SHIPPED / "calm", src)
    for name in ("policy.json", "checksums.json"):
        (src / name).unlink()
    (src / "checkpoint").mkdir()  # a run folder (its checkpoint's files are not needed here)
    want = json.loads((REAL_SHIPPED / "calm" / "policy.json").read_text())
    assert ship.main([str(src), "--name", "old_run"]) == 0
    capsys.readouterr()
    got = json.loads((shipped / "old_run" / "policy.json").read_text())
    assert got["env_id"] == want["env_id"] and not (src / "policy.json").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["training.evaluate", "--policy", "calm"],
        ["training.train", "--config", "configs/train/smoke.yaml"],  # (nothing is written)
        ["training.ship", "--help"],
        ["training.distill", "--help"],
    ],
)
def test_a_command_with_a_bad_mujoco_gl_is_one_line_exit_2(argv):
    """MuJoCo's import refused the variable with a traceback, exit 1 (`training.evaluate`
    first; the trainer, `ship` and `distill` until a helper's fuzzing found them)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, "-m", *argv],
        capture_output=True, text=True, cwd=root, timeout=120,
        env={**os.environ, "MUJOCO_GL": "bogus"},
    )  # fmt: skip
    assert out.returncode == 2, out.stderr
    assert out.stderr.startswith("error: invalid value for environment variable MUJOCO_GL")
    assert out.stderr.count("\n") == 1


def test_ship_from_a_runs_best_keeps_the_runs_records(shipped, smoke_run, tmp_path, capsys):
    """`RUN/best` is a policy folder of its own; its run's config, versions and revision are in
    the folder above it, as for `RUN/checkpoint` (they were dropped, so `training.distill
    --from` the shipped policy failed for want of its config.yaml)."""
    run = tmp_path / "run"
    shutil.copytree(smoke_run, run)
    assert ship.main([str(run / "best"), "--name", "from_best"]) == 0
    capsys.readouterr()
    for f in ("config.yaml", "versions.json", "git_rev.txt"):
        assert (shipped / "from_best" / f).exists(), f
    assert loading.load_policy("from_best").env_id == "MahruWalkRobust-v1"


def test_ship_refuses_mirroring_a_mirrored_policy(shipped, run, capsys):
    assert ship.main([str(run), "--name", "m", "--mirrored"]) == 0
    capsys.readouterr()
    rc = ship.main([str(shipped / "m"), "--name", "m2", "--mirrored"])
    refused(capsys, rc, "mirrored already")


def test_a_policy_json_naming_other_residuals_than_the_model_is_refused(shipped, run, capsys):
    """The model acts on 6 residuals; a policy.json that switches the torso residual on named
    an env of 8 actions: it loaded, shipped, and failed at its first step."""
    meta = json.loads((run / "policy.json").read_text())
    meta["env_kwargs"]["torso_residual"] = True
    (run / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(loading.PolicyError, match="the model's spaces"):
        loading.load_policy(run)
    refused(capsys, ship.main([str(run), "--name", "bad"]), "the model's spaces")
    assert not (shipped / "bad").exists()


def test_a_run_folder_named_best_or_checkpoint_is_its_own_run(tmp_path):
    """`run_folder_of` goes up from a run's `best/` or `checkpoint/` (no config.yaml of their
    own), not from a run that is itself named so (ship and distill lost its records)."""
    run = tmp_path / "runs" / "best"
    shutil.copytree(REAL_SHIPPED / "robust_v1", run)
    (tmp_path / "runs" / "config.yaml").write_text("env_id: MahruWalk-v1\n")
    assert loading.run_folder_of(run) == run  # has its own config.yaml
    inner = run / "best"
    inner.mkdir()
    assert loading.run_folder_of(inner) == run
    assert loading.run_folder_of(tmp_path / "elsewhere" / "best") == tmp_path / "elsewhere" / "best"


def test_ship_needs_a_name(shipped, run, capsys):
    """`--name` defaulted to `default`: `training.ship runs/X` replaced the shipped `default`."""
    before = tree(shipped)
    with pytest.raises(SystemExit) as exc:
        ship.main([str(run)])
    assert exc.value.code == 2 and "--name" in capsys.readouterr().err
    assert tree(shipped) == before


@pytest.mark.parametrize("content", [b"junk: [", b"", b"\xff\xfe"])
def test_ship_refuses_a_run_whose_config_is_damaged(shipped, run, capsys, content):
    """It copied and checksummed a config.yaml that was no YAML: `training.distill --from` the
    shipped name then failed with a traceback."""
    (run / "config.yaml").write_bytes(content)
    before = tree(shipped)
    refused(capsys, ship.main([str(run), "--name", "new"]), "config.yaml")
    assert tree(shipped) == before
