"""A damaged, foreign or incomplete trajectory.npz: one line and exit 2 from every reader.

``verify --run`` and ``replay`` read a run folder's ``trajectory.npz`` through
``drake_fxt.trajectory_file.read_trajectory``; these tests damage the file in
the ways a disk, a copy or a colleague does and check the one line.
"""

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from _helpers import bare_run_folder

from drake_fxt.cli import EXIT_USAGE, main
from drake_fxt.config import config_from_yaml_text, dump_config
from drake_fxt.io import write_npz
from drake_fxt.run import simulate
from drake_fxt.trajectory_file import TrajectoryFileError, read_trajectory


@pytest.fixture(scope="module")
def arrays() -> dict:
    """The arrays of a real 0.05 s paper run (with its densely sampled start)."""
    cfg = config_from_yaml_text("scenario:\n  t_final: 0.05\n", source="test")
    res = simulate(cfg)
    assert res.status == "complete" and len(res.t_start) > 1
    return {"config": dump_config(cfg), "arrays": res.arrays()}


@pytest.fixture()
def run(arrays, tmp_path) -> Path:
    """A run folder (config.yaml, manifest, trajectory.npz) of that run."""
    return bare_run_folder(tmp_path / "run", arrays["config"], arrays["arrays"],
                           status="complete", reason=None, t_end=0.05)


def _tiny(path: Path) -> dict:
    """A small npz of t, q, u, v (4 samples, 2 joints) at ``path``; its arrays."""
    t = np.linspace(0.0, 0.03, 4)
    a = {"t": t, "q": np.outer(t, [1.0, 2.0]), "u": np.outer(t, [3.0, 4.0]),
         "v": np.outer(t, [5.0, 6.0])}
    write_npz(path, a)
    return a


def _refused(path: Path, want: dict) -> bool:
    """Whether ``path`` is refused in one line that names it; else it must read as ``want``."""
    try:
        got = read_trajectory(path, 2, needs=("q", "u", "v"))
    except TrajectoryFileError as e:
        assert "\n" not in str(e) and str(e).startswith(f"{path}: ")
        return True
    for k, a in want.items():
        assert got[k].dtype == a.dtype and np.array_equal(got[k], a), k
    return False


def test_a_real_run_reads_back_whole(arrays, tmp_path):
    path = tmp_path / "trajectory.npz"
    write_npz(path, arrays["arrays"])
    got = read_trajectory(path, 2, needs=("q", "u", "v"))
    assert got.keys() == arrays["arrays"].keys()
    assert all(np.array_equal(got[k], a) for k, a in arrays["arrays"].items())


def test_every_bit_flip_is_refused_in_one_line_or_harmless(tmp_path):
    path = tmp_path / "trajectory.npz"
    want = _tiny(path)
    raw = path.read_bytes()
    refused = 0
    for i in range(len(raw)):
        flipped = bytearray(raw)
        flipped[i] ^= 1 << (i % 8)
        path.write_bytes(bytes(flipped))
        refused += _refused(path, want)
    assert refused > len(raw) // 2  # most bytes are data, headers or CRCs


def test_every_truncation_is_refused_in_one_line(tmp_path):
    path = tmp_path / "trajectory.npz"
    _tiny(path)
    raw = path.read_bytes()
    for n in range(len(raw)):
        path.write_bytes(raw[:n])
        with pytest.raises(TrajectoryFileError, match="damaged or not an .npz file"):
            read_trajectory(path, 2)


def _member_data(raw: bytes, name: str) -> int:
    """The offset of the middle of member ``name``'s compressed data in the zip ``raw``."""
    with zipfile.ZipFile(io.BytesIO(raw)) as z:
        info = z.getinfo(name)
    header = 30 + int.from_bytes(raw[info.header_offset + 26:info.header_offset + 28], "little") \
        + int.from_bytes(raw[info.header_offset + 28:info.header_offset + 30], "little")
    return info.header_offset + header + info.compress_size // 2


def _damage(path: Path, how: str, need: str) -> None:
    """Damage the npz at ``path``; ``need`` is the array the command reads."""
    raw = path.read_bytes()
    with np.load(path) as d:
        a = dict(d)
    if how == "truncated":
        path.write_bytes(raw[:len(raw) // 2])
    elif how == "bit flip in one array":  # the zip's directory is intact: np.load opens it
        at = _member_data(raw, f"{need}.npy")
        path.write_bytes(raw[:at] + bytes([raw[at] ^ 0x10]) + raw[at + 1:])
        np.load(path).close()
    elif how == "missing":
        np.savez(path, **{k: v for k, v in a.items() if k != need})
    elif how == "misshapen":
        a["q"] = np.zeros((len(a["t"]), 3))
        np.savez(path, **a)
    elif how == "pickled":
        a[need] = np.array([object()] * len(a["t"]), dtype=object)
        np.savez(path, **a)
    elif how == "a .npy":
        with open(path, "wb") as f:
            np.save(f, a["q"])


COMMANDS = {"verify": (["verify", "--run", "RUN", "--samples", "100", "--sweep-points", "1",
                        "--quiet"], "u", "verification"),
            "replay": (["replay", "RUN"], "q", "replay.html")}
EXPECTED = {"truncated": "damaged or not an .npz file that drake-fxt wrote (BadZipFile",
            "bit flip in one array": "damaged or not an .npz file that drake-fxt wrote",
            "missing": "no array NEED (COMMAND needs t, NEED",
            "misshapen": "q has shape (N, 3), expected (N, 2)",
            "pickled": "Object arrays cannot be loaded when allow_pickle=False",
            "a .npy": "a single .npy array, not an .npz archive"}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("how", EXPECTED)
def test_a_damaged_trajectory_is_one_line_and_exit_2(command, how, run, capsys):
    argv, need, output = COMMANDS[command]
    npz = run / "trajectory.npz"
    n_samples = len(np.load(npz)["t"])
    _damage(npz, how, need)
    assert main([str(run) if x == "RUN" else x for x in argv]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    expected = EXPECTED[how].replace("NEED", need).replace("COMMAND", command).replace(
        "N,", f"{n_samples},")
    assert f"{npz}: " in err and expected in err, err
    assert "simulate' again" in err
    assert not (run / output).exists()


def test_each_misshapen_array_is_named_with_its_expected_shape(arrays, tmp_path):
    a = dict(arrays["arrays"])
    N, M = len(a["t"]), len(a["t_start"])
    a.update(q=a["q"][:, :1], sigma=a["sigma_joints"], u_start=a["u_start"][1:],
             t=a["t"].astype(str))
    del a["v"]
    path = tmp_path / "trajectory.npz"
    write_npz(path, a)
    with pytest.raises(TrajectoryFileError) as e:
        read_trajectory(path, 2, needs=("q", "u", "v"), command="verify")
    msg = str(e.value)
    assert "no array v (verify needs t, q, u, v)" in msg
    assert "not numbers: t (<U" in msg
    assert f"q has shape ({N}, 1), expected ({N}, 2)" in msg
    assert f"sigma has shape ({N}, 2), expected ({N},)" in msg
    assert f"u_start has shape ({M - 1}, 2), expected ({M}, 2)" in msg
    assert f"({N} samples of t, {M} samples of t_start; 2 joints in the run's model)" in msg
    del a["t_start"]
    write_npz(path, {**a, "t": np.zeros((N, 1))})
    with pytest.raises(TrajectoryFileError, match=r"t has shape \(\d+, 1\), expected \(N,\).*"
                                                  r"q_start, .* without t_start"):
        read_trajectory(path, 2)
    write_npz(path, {"t": np.zeros(0), "q": np.zeros((0, 2))})
    with pytest.raises(TrajectoryFileError, match="t holds no samples"):
        read_trajectory(path, 2, needs=("q",))


def test_an_unreadable_file_says_why(tmp_path):
    (tmp_path / "trajectory.npz").mkdir()
    with pytest.raises(TrajectoryFileError, match=r"trajectory.npz: cannot be read \(Is a "
                                                  r"directory\)$"):
        read_trajectory(tmp_path / "trajectory.npz", 2)


DAMAGED_FOLDER = {"manifest without status": ("manifest.json", None),
                  "manifest not JSON": ("manifest.json", "{not json"),
                  "metrics not JSON": ("metrics.json", "\x00\x01 not json"),
                  "metrics a list": ("metrics.json", "[1, 2]")}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("how", DAMAGED_FOLDER)
def test_a_damaged_manifest_or_metrics_file_is_one_line_and_exit_2(command, how, run, capsys):
    argv, _, output = COMMANDS[command]
    name, text = DAMAGED_FOLDER[how]
    if text is None:
        man = json.loads((run / name).read_text())
        del man["status"]
        text = json.dumps(man)
    (run / name).write_text(text)
    assert main([str(run) if x == "RUN" else x for x in argv]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert name in err or "manifest" in err, err
    assert not (run / output).exists()
