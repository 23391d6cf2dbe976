"""Animations: frame counts, the drawn arm against the forward kinematics, the CLI's files and
the HTML replay opened in a real browser (headless Chromium, network off)."""

from __future__ import annotations

import contextlib
import io
import re
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from clikqp.app import animation
from clikqp.app.animation import (
    FPS,
    MOTION_TOLERANCE,
    chain_frames,
    distinct_motions,
    frame_samples,
    most_different,
    render,
)
from clikqp.app.cli import main
from clikqp.app.methods import run_method
from clikqp.app.scenario import load_scenario
from clikqp.configuration import Configuration
from clikqp.errors import OutputError
from clikqp.models.base import RobotModel

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = Path("/usr/bin/chromium")
MAX_GIF_BYTES = 30 * 1024**2


def _runs(task: str, duration: float, names: list[str]) -> dict:
    scenario = load_scenario(ROOT / "tasks" / task)
    scenario = replace(scenario, duration=duration)
    return {s.name: run_method(scenario, s, "daqp")[0] for s in scenario.methods if s.name in names}


@pytest.mark.parametrize(
    ("task", "names", "dims"),
    [("paper_planar3.toml", ["free", "OM A"], 2), ("paper_spatial4.toml", ["OM A"], 3),
     ("panda_pose.toml", ["OM A"], 3)],
)
def test_frames_and_drawn_joints_are_the_forward_kinematics(tmp_path, task, names, dims):
    runs = _runs(task, 0.2, names)
    fps = 50.0  # 0.2 s: 11 frames
    rendered = render(runs, tmp_path / "a.gif", fps=fps, progress=False)
    assert rendered.frames == 11
    assert Image.open(rendered.path).n_frames == rendered.frames
    for name, run in runs.items():
        samples = frame_samples(run.t, fps)
        np.testing.assert_allclose(run.t[samples], np.arange(11) / fps, atol=1e-9)
        drawn = rendered.drawn[name]
        assert len(drawn) == rendered.frames
        frames = chain_frames(run.model)
        for k, sample in enumerate(samples):
            config = Configuration(run.model, run.q[sample])
            expected = np.array([config.frame_position(f) for f in frames])
            if dims == 2:  # a planar panel draws x and y
                expected[:, 2] = 0.0
            np.testing.assert_allclose(drawn[k], expected, atol=1e-12)
        assert np.allclose(drawn[-1][-1], run.position[samples[-1]], atol=1e-12)  # the tool


def test_chain_frames_of_each_kind_of_arm():
    planar = load_scenario(ROOT / "tasks" / "paper_planar3.toml").model
    panda = load_scenario(ROOT / "tasks" / "panda_pose.toml").model
    assert chain_frames(planar) == ("base", "link1", "link2", "link3", "tool")
    assert chain_frames(panda) == (
        "universe", *(f"panda_joint{i}" for i in range(1, 8)), "panda_hand_tcp")


def _short_copy(task: str, tmp_path: Path, duration: float) -> Path:
    """Return a copy of a task file with a shorter duration (2 s: 51 frames at 25 fps)."""
    text = (ROOT / "tasks" / task).read_text(encoding="utf-8")
    text, count = re.subn(r"(?m)^duration = .*$", f"duration = {duration}", text)
    assert count == 1
    copy = tmp_path / task
    copy.write_text(text, encoding="utf-8")
    return copy


def _animate(task: str, tmp_path: Path, methods: list[str]) -> tuple[Path, str]:
    """Run `clikqp run TASK --animate` on a 2 s copy as if ffmpeg were missing (the MP4 has
    its own test): return the output folder and stdout."""
    out = tmp_path / "out"
    stdout = io.StringIO()
    with pytest.MonkeyPatch.context() as patch, contextlib.redirect_stdout(stdout):
        patch.setattr(animation.mpl_animation.writers, "is_available", lambda name: False)
        code = main(["run", str(_short_copy(task, tmp_path, 2.0)), "--animate", "--no-plots",
                     "--methods", *methods, "--out", str(out)])
    assert code == 0, stdout.getvalue()
    return out, stdout.getvalue()


def _check_gif(path: Path) -> None:
    assert FPS == 25
    with Image.open(path) as gif:
        assert gif.n_frames == 2 * FPS + 1 >= 50
        assert gif.info["duration"] == 1000 // FPS
    assert 0 < path.stat().st_size < MAX_GIF_BYTES


def test_cli_animates_the_planar_case(tmp_path):
    out, stdout = _animate("paper_planar3.toml", tmp_path, ["OM A"])
    _check_gif(out / "animation.gif")
    assert not (out / "replay.html").exists()
    assert "animation.gif" in stdout
    assert "ffmpeg not found: the animation is written as GIF only" in stdout
    assert not (out / "animation.mp4").exists()


@pytest.fixture(scope="module")
def panda_out(tmp_path_factory):
    return _animate("panda_pose.toml", tmp_path_factory.mktemp("panda"), ["OM A"])


def test_cli_animates_the_panda_with_an_offline_replay(panda_out):
    out, stdout = panda_out
    _check_gif(out / "animation.gif")
    html = (out / "replay.html").read_text(encoding="utf-8")
    assert "new MeshCat.Viewer" in html and "handle_command_bytearray" in html
    external = re.findall(r"<(?:script|link|img)\b[^>]*\b(?:src|href)\s*=\s*[\"']?(?:https?:)?//",
                          html, flags=re.IGNORECASE)
    assert external == []
    assert "replay.html" in stdout and "http://" not in stdout  # no meshcat server URL


def _screenshot(html: Path, png: Path, profile: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--proxy-server=127.0.0.1:9", f"--user-data-dir={profile}",
         f"--screenshot={png}", "--window-size=1024,768", "--virtual-time-budget=10000",
         html.resolve().as_uri()],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )


def _robot_fraction(png: Path) -> float:
    """Return the fraction of the picture's centre in white or light grey (the Panda's meshes;
    meshcat's background is a blue gradient)."""
    pixels = np.asarray(Image.open(png).convert("RGB")).astype(int)
    h, w, _ = pixels.shape
    centre = pixels[h // 4 : 3 * h // 4, w // 4 : 3 * w // 4]
    light = (centre.min(axis=2) > 150) & (np.ptp(centre, axis=2) < 40)
    return float(light.mean())


def _dump_dom(html: Path, profile: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
         "--disable-background-networking", "--proxy-server=127.0.0.1:9",
         f"--user-data-dir={profile}", "--virtual-time-budget=10000", "--dump-dom",
         html.resolve().as_uri()],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )


def test_the_replay_has_its_method_time_play_pause_and_slider(panda_out):
    out, _ = panda_out
    html = (out / "replay.html").read_text(encoding="utf-8")
    controls = html[html.rindex('<div id="clikqp-replay"'):]
    assert '<button id="clikqp-play"' in controls and 'type="range"' in controls
    assert '{"method": "OM A", "duration": 2.0, "step": 0.04}' in controls  # 51 frames
    assert controls.index("</script>") < controls.index("</body>")  # inside the page


def test_replay_shows_the_robot_in_headless_chromium(panda_out, tmp_path):
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} is missing: install Debian's chromium package to run the "
                    "browser check of the HTML replay")
    import meshcat

    with contextlib.redirect_stdout(io.StringIO()):
        viewer = meshcat.Visualizer()
    try:
        empty = tmp_path / "empty.html"
        empty.write_text(viewer.static_html(), encoding="utf-8")
    finally:
        viewer.window.server_proc.kill()
        viewer.window.server_proc.wait()
    out, _ = panda_out
    shots = {"replay": (out / "replay.html", tmp_path / "replay.png"),
             "empty": (empty, tmp_path / "empty.png")}
    browsers = [_screenshot(html, png, tmp_path / f"profile_{name}")
                for name, (html, png) in shots.items()]
    dom = _dump_dom(out / "replay.html", tmp_path / "profile_dom")
    for browser in browsers:
        assert browser.wait(timeout=120) == 0
    page, _ = dom.communicate(timeout=120)
    bar = re.search(r'<div id="clikqp-replay"[^>]*>', page)
    assert bar is not None and "method: OM A" in page
    assert re.search(r"t = \d\.\d\d s / 2\.00 s", page)
    loops = re.search(r'data-loops="(\d+)"', bar.group(0))
    print(f"replay restarted {loops.group(1) if loops else 0} times in 10 s of virtual time")
    assert loops is not None and int(loops.group(1)) >= 1  # a 2 s replay loops
    robot, background = (_robot_fraction(png) for _, png in shots.values())
    print(f"light pixels in the centre: replay {robot:.2%}, empty scene {background:.2%}")
    assert robot > 0.01, f"only {robot:.2%} of the centre shows the robot"
    assert background < 0.002, f"the empty scene has {background:.2%} light pixels"


def _chain_gap(a, b) -> float:
    """The largest distance (m) between two runs' chain points at the animation frames,
    from the forward kinematics directly."""
    frames = chain_frames(a.model)
    gap = 0.0
    for sample in frame_samples(a.t):
        ca, cb = Configuration(a.model, a.q[sample]), Configuration(b.model, b.q[sample])
        gap = max(gap, max(np.linalg.norm(ca.frame_position(f) - cb.frame_position(f))
                           for f in frames))
    return gap


def test_methods_that_move_alike_share_a_group_and_the_most_different_are_kept():
    runs = _runs("paper_planar3.toml", 0.4, ["free", "OM A", "OM B p=6"])
    runs["OM A again"] = runs["OM A"]
    groups = distinct_motions(runs)
    gaps = {(a, b): _chain_gap(runs[a], runs[b]) for a in runs for b in runs}
    assert groups == {"free": ["free"], "OM A": ["OM A", "OM A again"],
                      "OM B p=6": ["OM B p=6"]}
    assert min(gaps["free", "OM A"], gaps["free", "OM B p=6"], gaps["OM A", "OM B p=6"]) \
        > MOTION_TOLERANCE
    farthest = max(("OM A", "OM B p=6"), key=lambda name: gaps["free", name])
    assert most_different(groups, runs, 2) == [
        name for name in ("free", "OM A", "OM B p=6") if name in ("free", farthest)]


def test_unchosen_methods_get_a_panel_per_distinct_motion(tmp_path):
    scenario = load_scenario(ROOT / "tasks" / "paper_planar3.toml")
    scenario = replace(scenario, duration=0.2)
    names = ["free", "OM A", "WQP OM A"]
    runs = {s.name: run_method(scenario, s, "daqp")[0] for s in scenario.methods
            if s.name in names}
    said: list[str] = []
    groups = distinct_motions(runs)
    written = animation.animate_scenario(scenario, runs, tmp_path, (30.0, 30.0),
                                         say=said.append, progress=False)
    assert f"{len(groups)} distinct motions among 3 methods" in " ".join(said)
    assert "--view not used: a planar arm is drawn in its x-y plane" in said
    with Image.open(written[0]) as gif:  # one panel per group, 3.6 in at 100 dpi each
        assert gif.size[0] == round(len(groups) * 3.6 * 100)


class _NoChain(RobotModel):
    """An arm with no frames to join: nothing to draw."""

    name = "no_chain"
    end_frame = "tip"
    frame_names = ("tip",)

    def frame_kinematics(self, q, frame, position, rotation, jacobian):
        raise NotImplementedError

    def kinematics(self, q, position, rotation, jacobian):
        raise NotImplementedError

    def frame_drift(self, q, qdot, frame, out):
        raise NotImplementedError


def test_an_arm_without_a_chain_or_an_unwritable_file_is_an_output_error(tmp_path):
    with pytest.raises(OutputError, match="cannot draw model 'no_chain'"):
        chain_frames(_NoChain())
    runs = _runs("paper_planar3.toml", 0.04, ["OM A"])
    with pytest.raises(OutputError, match=r"cannot write .*missing"):
        render(runs, tmp_path / "missing" / "a.gif", progress=False)


def test_an_mp4_beside_the_gif_where_ffmpeg_is(tmp_path):
    from matplotlib.animation import writers

    if not writers.is_available("ffmpeg"):
        pytest.skip("ffmpeg is not installed: the animation is GIF only")
    rendered = render(_runs("paper_planar3.toml", 0.2, ["OM A"]), tmp_path / "a.gif",
                      progress=False)
    assert rendered.mp4 == tmp_path / "a.mp4"
    assert rendered.mp4.read_bytes()[4:8] == b"ftyp"  # an ISO media file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif", "a.mp4"]  # no temporaries
