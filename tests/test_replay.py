"""The Meshcat replay (drake_fxt.replay, ``drake-fxt replay``, ``simulate --html``).

The browser tests open the files from disk in headless Chromium (Debian's ``chromium``
package; ``.ci/run`` installs it) with the flags under which WebGL draws (SwiftShader),
and compare screenshots pixel by pixel.
"""

import html
import json
import re
import shutil
import socket
import subprocess
from dataclasses import replace
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

import drake_fxt
from drake_fxt import replay
from drake_fxt.cli import EXIT_INCOMPLETE, EXIT_OK, EXIT_USAGE, main
from drake_fxt.config import config_from_yaml_text, dump_config, load_config
from drake_fxt.io import read_manifest
from drake_fxt.outputs import read_run
from drake_fxt.plant.model import ModelConfig, load_model, paper_model
from drake_fxt.replay import (
    GENERATOR_TAG,
    Motion,
    ReplayError,
    desired_style,
    open_meshcat,
    replay_html,
    write_replay,
)
from drake_fxt.run import simulate

HERE = Path(__file__).parent
THREE_LINK = ModelConfig(file="package://drake_fxt/three_link_arm.urdf")

from _helpers import bare_run_folder, needs_models, panda_model, three_link_yaml  # noqa: E402
from _html import scripts  # noqa: E402

PANDA = panda_model()

CHROMIUM = shutil.which("chromium")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="needs headless Chromium: apt-get install -y chromium (Debian's "
                             "chromium package; .ci/run installs it)")


# --- run folders ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def paper_run(tmp_path_factory) -> Path:
    """A complete 1 s paper run written by ``drake-fxt simulate --html``."""
    tmp = tmp_path_factory.mktemp("paper")
    cfg = tmp / "short.yaml"
    cfg.write_text("scenario:\n  t_final: 1.0\n")
    out = tmp / "run"
    assert main(["simulate", "--config", str(cfg), "--out", str(out), "--quiet",
                 "--html"]) == EXIT_OK
    return out


@pytest.fixture(scope="module")
def stopped_run(tmp_path_factory) -> Path:
    """A real paper run that leaves the envelope at about 0.38 s (u_max 1 N m), no figures."""
    cfg = config_from_yaml_text("scenario:\n  t_final: 1.0\n  u_max: 1.0\n", source="test")
    res = simulate(cfg)
    assert res.status == "incomplete" and res.t_end < 0.6
    return bare_run_folder(tmp_path_factory.mktemp("stopped") / "run", dump_config(cfg),
                           res.arrays(), status=res.status, reason=res.reason,
                           t_end=res.t_end)


def _copy(run: Path, to: Path) -> Path:
    shutil.copytree(run, to)
    return to


def _display(model: ModelConfig):
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    arm = load_model(model, HERE, plant)
    return builder.Build(), arm


def _motion(n: int, t_final: float, q0: np.ndarray, stopped_at: float | None = None) -> Motion:
    """A smooth motion of n joints that converges onto its desired motion."""
    t = np.arange(0.0, t_final + 1e-9, 0.01)
    q_des = q0 + 0.4 * np.sin(np.outer(t, 1.0 + 0.3 * np.arange(n)))
    q = q_des + 0.3 * np.exp(-3.0 * t)[:, None]
    return Motion(t, q, q_des, stopped_at=stopped_at,
                  reason=None if stopped_at is None else "a test stop")


# --- the file ------------------------------------------------------------------------

@pytest.mark.slow
def test_simulate_html_writes_the_replay_into_the_manifest(paper_run):
    html = (paper_run / "replay.html").read_text()
    assert GENERATOR_TAG in html
    assert "replay.html" in read_manifest(paper_run)["files"]


def test_a_run_folder_with_its_replay_keeps_the_readme_layout(paper_run):
    from _layout import run_layout_problems

    assert run_layout_problems(paper_run) == []


def test_replay_needs_no_network(paper_run):
    html = (paper_run / "replay.html").read_text()
    tags = re.findall(r"<(?:script|link|img|iframe|source|embed)\b[^>]*>", html, re.I)
    assert tags and all(not re.search(r"\b(?:src|href)\s*=", tag, re.I) for tag in tags), tags
    # Meshcat's commands and assets come as data: URLs, never from a server.
    fetched = re.findall(r"fetch\(\s*([\"'])([^\"']{0,40})", html)
    assert fetched and all(url.startswith("data:") for _, url in fetched)
    assert not re.search(r"url\(\s*[\"']?https?:", html)


def test_replay_replaces_only_its_own_file(paper_run, tmp_path):
    run = _copy(paper_run, tmp_path / "run")
    first = (run / "replay.html").stat().st_size
    write_replay(run, fps=5)
    assert (run / "replay.html").stat().st_size < first  # 5 fps: fewer frames than 30
    assert read_manifest(run)["files"].count("replay.html") == 1
    foreign = tmp_path / "mine.html"
    foreign.write_text("<html>my notes</html>")
    with pytest.raises(ReplayError, match="not a replay that drake-fxt wrote"):
        write_replay(run, foreign)
    assert foreign.read_text() == "<html>my notes</html>"
    with pytest.raises(ReplayError, match="is a folder"):
        write_replay(run, tmp_path)
    outside = write_replay(run, tmp_path / "elsewhere.html", fps=5)
    assert GENERATOR_TAG in outside.read_text()
    assert "elsewhere.html" not in json.dumps(read_manifest(run))  # outside the folder


def test_replay_command_writes_and_registers(paper_run, tmp_path, capsys):
    run = _copy(paper_run, tmp_path / "run")
    (run / "replay.html").unlink()
    man = json.loads((run / "manifest.json").read_text())
    man["files"].remove("replay.html")
    (run / "manifest.json").write_text(json.dumps(man))
    assert main(["replay", str(run), "--fps", "10"]) == EXIT_OK
    assert f"replay: {run / 'replay.html'}" in capsys.readouterr().out
    assert "replay.html" in read_manifest(run)["files"]


def test_help_gives_the_default_fps(capsys):
    with pytest.raises(SystemExit):
        main(["replay", "--help"])
    assert f"(default: {replay.DEFAULT_FPS:g})" in " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize("case", ["no folder", "no manifest", "no trajectory"])
def test_replay_errors_exit_2(case, paper_run, tmp_path, capsys):
    run = tmp_path / "run"
    if case == "no manifest":
        run.mkdir()
        (run / "notes.txt").write_text("mine")
    elif case == "no trajectory":
        _copy(paper_run, run)
        (run / "trajectory.npz").unlink()
        (run / "replay.html").unlink()
    assert main(["replay", str(run)]) == EXIT_USAGE
    err = capsys.readouterr().err
    expected = {"no folder": "no such run folder", "no manifest": "holds no drake-fxt manifest",
                "no trajectory": "no trajectory.npz"}[case]
    assert expected in err and "Traceback" not in err
    assert not (run / "replay.html").exists()


def test_bad_fps_exits_2(paper_run, capsys):
    assert main(["replay", str(paper_run), "--fps", "0"]) == EXIT_USAGE
    assert "--fps" in capsys.readouterr().err
    diagram, arm = _display(paper_model())
    with pytest.raises(ValueError, match="fps"):
        replay_html(diagram, arm.plant, _motion(2, 0.2, np.zeros(2)), fps=float("nan"))


def test_no_free_port_exits_2(paper_run, tmp_path, monkeypatch, capsys):
    run = _copy(paper_run, tmp_path / "run")
    before = (run / "replay.html").read_bytes()
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        monkeypatch.setattr(replay, "PORT", port)
        assert main(["replay", str(run)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert f"port {port}" in err and "free local TCP port" in err
    assert (run / "replay.html").read_bytes() == before


def test_meshcat_disabled_by_drake_allow_network_exits_2(paper_run, tmp_path, monkeypatch,
                                                          capsys):
    run = _copy(paper_run, tmp_path / "run")
    monkeypatch.setenv("DRAKE_ALLOW_NETWORK", "none")
    assert main(["replay", str(run)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "DRAKE_ALLOW_NETWORK='none'" in err and "unset" in err


def test_a_model_that_cannot_be_rebuilt_names_the_python_function(paper_run, tmp_path,
                                                                  monkeypatch):
    run = _copy(paper_run, tmp_path / "run")
    monkeypatch.setattr(replay, "_model_of", lambda config: ModelConfig(file="gone.urdf"))
    with pytest.raises(ReplayError, match=r"cannot be rebuilt.*write_replay\(run_dir, "
                                          r"diagram=\.\.\., plant=\.\.\.\)"):
        write_replay(run)


def test_model_of_a_config_without_a_model_block_is_the_paper_arm(paper_config):
    model = replay._model_of(paper_config)
    assert model == paper_model()


# --- your own plant ------------------------------------------------------------------

def test_your_own_plant_replays_a_run_the_config_cannot_rebuild(tmp_path):
    """A 3-link run folder of a plant built in Python (synthetic q(t)).

    Earlier releases wrote such folders (``scenario.model.file: python://<name>``, the
    manifest's model not rebuildable); they still load, and replay needs your plant.
    """
    diagram, arm = _display(THREE_LINK)
    motion = _motion(3, 0.5, np.array([0.6, 0.3, 0.2]))
    text = three_link_yaml("0.5", "kN: 0.2").replace(
        "  model: {file: package://drake_fxt/three_link_arm.urdf}\n",
        "  model: {file: 'python://replay_arm'}\n").replace(
        "u_max: model", "u_max: [80, 40, 15]")
    model = {"file": "python://replay_arm", "n": 3, "joint_names": list(arm.joint_names),
             "effort_limits": [80.0, 40.0, 15.0], "tip_frame": "", "rebuildable": False}
    run = bare_run_folder(tmp_path / "run", text,
                          {"t": motion.t, "q": motion.q, "q_des": motion.q_des},
                          status="complete", reason=None, t_end=0.5, model=model)
    with pytest.raises(ReplayError, match=r"python://replay_arm.*write_replay\(run_dir, "
                                          r"diagram=\.\.\., plant=\.\.\.\)"):
        write_replay(run)
    path = write_replay(run, diagram=diagram, plant=arm.plant, fps=10)
    assert GENERATOR_TAG in path.read_text()
    assert "replay.html" in read_manifest(run)["files"]
    with pytest.raises(ValueError, match="give both"):
        write_replay(run, plant=arm.plant)


def test_joints_are_checked_against_q():
    diagram, arm = _display(THREE_LINK)
    motion = _motion(3, 0.2, np.zeros(3))
    with pytest.raises(ValueError, match=r"joints: 2 joint\(s\).*q has 3"):
        replay_html(diagram, arm.plant, motion, joints=["joint1", "joint2"])
    with pytest.raises(ValueError, match=r"joints\[1\]: 'elbow': no joint"):
        replay_html(diagram, arm.plant, motion, joints=["joint1", "elbow", "joint3"])


def test_simple_geometry_gets_a_ghost():
    diagram, arm = _display(THREE_LINK)
    meshcat = open_meshcat()
    replay_html(diagram, arm.plant, _motion(3, 0.3, np.zeros(3)), fps=10, meshcat=meshcat)
    assert meshcat.HasPath("/drake/arm") and meshcat.HasPath("/drake/ghost")
    assert not meshcat.HasPath("/drake/desired_tip_path")


@needs_models
def test_a_mesh_model_gets_the_desired_tip_path_not_a_second_copy():
    diagram, arm = _display(PANDA)
    home = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    meshcat = open_meshcat()
    html = replay_html(diagram, arm.plant, _motion(7, 0.3, home), joints=list(arm.joint_names),
                       tip_frame=arm.tip_frame, fps=10, meshcat=meshcat)
    assert meshcat.HasPath("/drake/arm") and meshcat.HasPath("/drake/desired_tip_path")
    assert not meshcat.HasPath("/drake/ghost")
    assert "desired path of panda_link7" in html


def test_desired_style_rule():
    assert desired_style(False) == "ghost" and desired_style(True) == "path"
    assert desired_style(True, "ghost") == "ghost"
    with pytest.raises(ValueError, match="desired: 'shadow'"):
        desired_style(False, "shadow")


def test_motion_is_cut_before_non_finite_samples():
    t = np.linspace(0.0, 1.0, 11)
    q = np.zeros((11, 2))
    q[7:] = np.nan
    cut = Motion(t, q).checked()
    assert len(cut.t) == 7 and cut.stopped_at == pytest.approx(0.6)
    assert "not finite from t = 0.7" in cut.reason
    with pytest.raises(ValueError, match="strictly increasing"):
        Motion(t[::-1], q).checked()
    with pytest.raises(ValueError, match="q_des"):
        Motion(t, q, np.zeros((11, 3))).checked()
    with pytest.raises(ValueError, match="n >= 1"):
        Motion(t, np.zeros((11, 0))).checked()


def test_motion_of_a_stopped_run(stopped_run):
    res = read_run(stopped_run)
    motion = Motion.from_run(res)
    assert motion.stopped_at == res.t_end and "envelope" in motion.reason


# --- names with markup --------------------------------------------------------------

#: A folder or config file name that turns the HTML parser's script states when it is
#: left unescaped in the page's inline JSON (and ends a comment or a title, if it could).
HOSTILE = "x_<!--<script>"
#: Text for the fields that may hold anything (a reason, a frame name).
HOSTILE_TEXT = "x_<!--<script></script></title><b>&amp;'\"\u2028"


@pytest.fixture(scope="module")
def hostile_run(tmp_path_factory) -> tuple[int, Path]:
    """``simulate --html`` of a run that stops early, from the config file ``x_<!--<script>.yaml``.

    Without ``--out`` the run folder is ``runs/x_<!--<script>``: the config file's
    name reaches the page as the folder's.  Returns the exit code and the folder.
    """
    tmp = tmp_path_factory.mktemp("hostile")
    cfg = tmp / f"{HOSTILE}.yaml"
    cfg.write_text("scenario:\n  t_final: 1.0\n  u_max: 1.0\n")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(tmp)
        rc = main(["simulate", "--config", str(cfg), "--quiet", "--html"])
    return rc, tmp / "runs" / HOSTILE


class _Title(HTMLParser):
    """The text of a page's ``<title>`` (character references resolved)."""

    def __init__(self) -> None:
        super().__init__()
        self.inside, self.text = False, ""

    def handle_starttag(self, tag, attrs):
        self.inside = self.inside or tag == "title"

    def handle_endtag(self, tag):
        self.inside = self.inside and tag != "title"

    def handle_data(self, data):
        self.text += data if self.inside else ""


def _page_config(page: str, reference: Path) -> tuple[str, dict]:
    """The page's title and the JSON of its inline script, read as a browser reads them.

    The page must have as many script elements as the ``reference`` replay (the
    split of :func:`_html.scripts`, the HTML tokenizer's script states).
    """
    found = scripts(page)
    assert len(found) == len(scripts(reference.read_text()))
    m = re.search(r"var cfg = (\{.*?\});\n", found[-1])
    assert m, "the page's own script is not its last script element"
    title = _Title()
    title.feed(page)
    return title.text, json.loads(m.group(1))


def test_inline_json_holds_no_markup():
    text = "</script><!--<script>&amp;\u2028\u00e9"
    js = replay.inline_json({"a": [text]})
    assert not set("<>&\u2028") & set(js) and js.isascii()
    assert json.loads(js) == {"a": [text]}


@pytest.mark.slow
def test_a_config_named_with_markup_keeps_the_page_working(hostile_run, paper_run):
    rc, run = hostile_run
    assert rc == EXIT_INCOMPLETE  # --html keeps a stopped run's exit code 3
    assert "replay.html" in read_manifest(run)["files"]
    title, cfg = _page_config((run / "replay.html").read_text(), paper_run / "replay.html")
    assert title == cfg["title"] == f"drake-fxt replay: {HOSTILE}"
    res = read_run(run)
    assert cfg["stopped_at"] == res.t_end and cfg["stop_text"].endswith(res.reason)


def _hostile_three_link(folder: Path) -> Path:
    """The three-link URDF with markup in its robot, link3, joint3 and tip frame names."""
    name = html.escape(HOSTILE_TEXT.replace("\u2028", ""), quote=True)
    src = (Path(drake_fxt.__file__).parent / "plant/models/three_link_arm.urdf").read_text()
    for old in ("three_link_arm", "link3", "joint3", "tip"):
        for attr in ("name", "link", "joint"):
            src = src.replace(f'{attr}="{old}"', f'{attr}="{old}_{name}"')
    path = folder / "hostile.urdf"
    path.write_text(src)
    return path


def test_markup_in_every_field_of_the_page_stays_text(paper_run, tmp_path):
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    arm = load_model(ModelConfig(file=str(_hostile_three_link(tmp_path))), tmp_path, plant)
    tip = arm.tip_frame
    assert tip.endswith(HOSTILE_TEXT.replace("\u2028", ""))
    motion = _motion(3, 0.3, np.zeros(3), stopped_at=0.2)
    motion = replace(motion, reason=HOSTILE_TEXT)
    page = replay_html(builder.Build(), plant, motion, joints=list(arm.joint_names),
                       tip_frame=tip, desired="path", title=HOSTILE_TEXT, fps=10)
    title, cfg = _page_config(page, paper_run / "replay.html")
    assert title == cfg["title"] == HOSTILE_TEXT
    assert cfg["stop_text"] == f"Stopped early at t = 0.2 s: {HOSTILE_TEXT}"
    assert cfg["legend"].startswith(f"blue line and sphere: the desired path of {tip} at "
                                    f"q_d(t); largest tracking error ")


# --- in a browser ----------------------------------------------------------------------

def _screenshots(out: Path, *views: tuple[Path, str]) -> list[np.ndarray]:
    """Headless Chromium screenshots (RGB, 0..1) of pages opened from disk, one per view.

    A view is a page and its fragment (``"#t=0.9"``).  The views are frames side
    by side in one 640 x 480 window each, in one Chromium run: a Chromium run
    takes 2-4 s, and each frame is the same pixels as the page in its own run.
    """
    import matplotlib.image

    width, height = 640, 480
    frames = "".join(
        f'<iframe src="{html.escape(page.resolve().as_uri() + fragment)}" style="position:'
        f'absolute; left:{k * width}px; top:0; width:{width}px; height:{height}px; '
        f'border:0"></iframe>' for k, (page, fragment) in enumerate(views))
    wrapper = out.with_suffix(".html")
    wrapper.write_text(f'<html><body style="margin:0; overflow:hidden">{frames}</body></html>')
    cmd = [CHROMIUM, "--headless=new", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
           "--no-sandbox", "--disable-background-networking", "--no-first-run",
           "--disable-component-update", "--disable-sync",
           f"--user-data-dir={out.parent / f'profile-{out.stem}'}",
           "--virtual-time-budget=10000", f"--window-size={len(views) * width},{height}",
           f"--screenshot={out}", wrapper.resolve().as_uri()]
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    img = matplotlib.image.imread(out)[..., :3]
    assert img.shape[:2] == (height, len(views) * width), img.shape
    return [img[:, k * width:(k + 1) * width] for k in range(len(views))]


def _centre(img: np.ndarray) -> np.ndarray:
    """The middle of the picture, clear of the label (top left) and the banner (bottom)."""
    h, w = img.shape[:2]
    return img[h // 5: 4 * h // 5, w // 5: 4 * w // 5]


def _differing(a: np.ndarray, b: np.ndarray) -> float:
    """The fraction of pixels of the centre that differ by more than 0.1 in a channel."""
    return float(np.mean(np.any(np.abs(_centre(a) - _centre(b)) > 0.1, axis=-1)))


def _red(img: np.ndarray) -> float:
    """The fraction of strongly red pixels in the centre."""
    c = _centre(img)
    return float(np.mean((c[..., 0] > 0.6) & (c[..., 1] < 0.35) & (c[..., 2] < 0.35)))


def _banner(img: np.ndarray) -> float:
    """The fraction of the bottom-left corner (the stopped-early banner) in its red."""
    h, w = img.shape[:2]
    c = img[h - h // 8:, : w // 2]
    return float(np.mean((c[..., 0] > 0.6) & (c[..., 1] < 0.2) & (c[..., 2] < 0.2)))


@pytest.fixture(scope="module")
def empty_scene(paper_run, tmp_path_factory) -> Path:
    """Meshcat's page with the replay's camera and lights, with the arm deleted."""
    diagram, arm = _display(paper_model())
    meshcat = open_meshcat()
    replay_html(diagram, arm.plant, Motion.from_run(read_run(paper_run)), meshcat=meshcat)
    meshcat.Delete("/drake")
    meshcat.DeleteRecording()
    page = tmp_path_factory.mktemp("empty") / "empty.html"
    page.write_text(meshcat.StaticHtml())
    return page


@pytest.mark.slow
@needs_chromium
def test_browser_draws_the_arm_and_seeks(paper_run, empty_scene, tmp_path):
    page = paper_run / "replay.html"
    empty, early, late = _screenshots(tmp_path / "shots.png", (empty_scene, ""),
                                      (page, "#t=0.1"), (page, "#t=0.9"))
    assert _differing(early, empty) > 0.02  # the arm is drawn where the empty scene has none
    assert _differing(late, empty) > 0.02
    assert _differing(early, late) > 0.01  # another moment: the arm has moved
    assert _red(early) < 1e-3 and _red(late) < 1e-3  # a complete run never turns red


@pytest.mark.slow
@needs_chromium
def test_browser_shows_the_stop(stopped_run, tmp_path):
    page = write_replay(stopped_run)
    t_end = read_run(stopped_run).t_end
    before, after = _screenshots(tmp_path / "shots.png", (page, f"#t={t_end / 2:.3f}"),
                                 (page, f"#t={t_end + 0.5:.3f}"))
    assert _red(before) < 1e-3
    assert _red(after) > 0.01  # the arm is red from the stop on


@pytest.mark.slow
@needs_chromium
def test_browser_shows_the_stop_of_a_run_named_with_markup(hostile_run, tmp_path):
    _, run = hostile_run
    page = run / "replay.html"
    t_end = read_run(run).t_end
    before, after = _screenshots(tmp_path / "shots.png", (page, f"#t={t_end / 2:.3f}"),
                                 (page, f"#t={t_end + 0.5:.3f}"))
    assert _red(before) < 1e-3 and _banner(before) < 1e-3
    assert _red(after) > 0.01 and _banner(after) > 0.01  # red arm and the banner


@pytest.mark.slow
def test_paper_run_replay_is_under_10_mb(tmp_path):
    cfg = load_config()
    res = simulate(cfg)
    assert res.status == "complete"
    run = bare_run_folder(tmp_path / "run", dump_config(cfg), res.arrays(),
                          status=res.status, reason=None, t_end=res.t_end)
    size = write_replay(run).stat().st_size
    assert size < 10e6, f"{size / 1e6:.2f} MB"




def test_a_full_disk_during_replay_is_one_line_and_leaves_the_folder_as_it_was(
        stopped_run, tmp_path, monkeypatch, capsys):
    import errno

    import drake_fxt.io as io_mod

    run = tmp_path / "run"
    shutil.copytree(stopped_run, run)
    before = {p.name: p.read_bytes() for p in run.iterdir()}

    def full(f):
        f.write(b"half")
        raise OSError(errno.ENOSPC, "No space left on device")

    real = io_mod._atomic
    monkeypatch.setattr(io_mod, "_atomic", lambda path, write: real(path, full))
    assert main(["replay", str(run)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "the disk is full" in err, err
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before  # no temp file, no entry


def _inside_view(camera, target, points, radii, fov_deg=75.0):
    """Whether every sphere (point, radius) is inside a 4:3 view from camera to target."""
    d = (camera - target) / np.linalg.norm(camera - target)
    up = np.array([0.0, 0.0, 1.0]) - d[2] * d
    up /= np.linalg.norm(up)
    right = np.cross(up, d)
    tan_v = np.tan(np.radians(fov_deg) / 2)
    rel = points.T - camera
    depth = -(rel @ d)
    ok_v = np.abs(rel @ up) + radii <= (depth - radii) * tan_v + 1e-9
    ok_h = np.abs(rel @ right) + radii <= (depth - radii) * 4 / 3 * tan_v + 1e-9
    return bool(np.all(ok_v & ok_h & (depth > radii)))


def test_the_camera_frames_each_geometry_whole_not_only_its_origin():
    from drake_fxt.replay import _camera

    rng = np.random.default_rng(3)
    points = rng.uniform(-0.5, 0.5, (3, 40)) + np.array([[0.0], [0.0], [0.5]])
    radii = rng.uniform(0.0, 0.3, 40)
    assert not _inside_view(*_camera(points), points, radii)  # origins only: cut off
    assert _inside_view(*_camera(points, radii), points, radii)


def test_shape_radii_hold_the_shapes():
    from pydrake.geometry import Box, Capsule, Cylinder, Ellipsoid, Sphere

    from drake_fxt.replay import _shape_radius

    assert _shape_radius(Box(2.0, 2.0, 1.0)) == pytest.approx(1.5)
    assert _shape_radius(Sphere(0.3)) == pytest.approx(0.3)
    assert _shape_radius(Cylinder(0.3, 0.8)) == pytest.approx(0.5)
    assert _shape_radius(Capsule(0.1, 1.0)) == pytest.approx(0.6)
    assert _shape_radius(Ellipsoid(0.1, 0.4, 0.2)) == pytest.approx(0.4)


def test_the_panel_gives_the_largest_tracking_error():
    from drake_fxt.replay import Motion, _legend

    t = np.linspace(0.0, 1.0, 11)
    q = np.zeros((11, 2))
    q_des = q.copy()
    q_des[4, 1] = 0.02
    text = _legend("ghost", "tip", Motion(t=t, q=q, q_des=q_des))
    assert text.startswith("solid: the arm at q(t); translucent blue")
    assert "max_i |z1_i| = 0.02 rad at t = 0.4 s" in text
    assert _legend("ghost", "tip", Motion(t=t, q=q)) == "arm: q(t) (no desired motion drawn)"
