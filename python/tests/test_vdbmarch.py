"""The vdbmarch Python module against the command line: the same images bit for bit, the same
errors (as exceptions), grids from files and from numpy arrays."""
import json
import os
import signal
import subprocess
import threading

import numpy as np
import pytest

import vdbmarch

DATA = os.environ["VDBMARCH_DATA"]
EXE = os.environ["VDBMARCH_EXE"]
SPHERE = {"density": {"type": "sphere", "radius": 1}}


def cli_render(tmp_path, scene, *flags):
    out = tmp_path / "cli.exr"
    subprocess.run([EXE, "render", scene, "-o", str(out), "-q", "--backend", "cpu", *flags],
                   check=True)
    return vdbmarch.read_exr(str(out))


@pytest.mark.parametrize("scene", ["cloud.json", "cutout.json", "fog.json", "cloud_grid.json",
                                   "fireball.json", "cloud_grid_skymap.json"])
def test_render_equals_the_cli_bit_for_bit(tmp_path, scene):
    path = os.path.join(DATA, "scenes", scene)
    image, stats = vdbmarch.render(path, resolution=(48, 27), backend="cpu")
    assert image.dtype == np.float32 and image.shape == (27, 48, 4)
    assert stats["backend"] == "cpu" and stats["resolution"] == [48, 27]
    reference = cli_render(tmp_path, path, "--res", "48x27")
    assert np.array_equal(image, reference)
    assert image[..., 3].max() > 0.0  # the medium is in view


def test_a_dict_scene_renders_as_its_file(tmp_path):
    path = os.path.join(DATA, "scenes", "cutout.json")
    with open(path) as f:
        scene = json.load(f)
    image, _ = vdbmarch.render(scene, resolution="32x18", spp=2, backend="cpu")
    assert np.array_equal(image, cli_render(tmp_path, path, "--res", "32x18", "--spp", "2"))


def test_errors_are_exceptions_with_the_cli_messages():
    with pytest.raises(vdbmarch.SceneError, match=r"<dict>: medium.g: must be between"):
        vdbmarch.render({**SPHERE, "medium": {"g": 2}})
    with pytest.raises(vdbmarch.SceneError, match="no-such-scene.json"):
        vdbmarch.render("no-such-scene.json")
    with pytest.raises(ValueError, match="--res: expected WxH"):
        vdbmarch.render(SPHERE, resolution="big")
    with pytest.raises(ValueError, match="samples per pixel must be between 1 and 65536"):
        vdbmarch.render(SPHERE, spp=0)
    with pytest.raises(TypeError, match="unexpected keyword argument 'sp'"):
        vdbmarch.render(SPHERE, sp=1)
    with pytest.raises(vdbmarch.VolumeError, match="missing.vdb"):
        vdbmarch.load_grid("missing.vdb")


def test_grids_load_once_and_render_as_densities(tmp_path):
    path = os.path.join(DATA, "grids", "cloud.vdb")
    grids = vdbmarch.info(path)
    assert [g["name"] for g in grids] == ["density"]
    grid = vdbmarch.load_grid(path)
    assert grid.info["active_voxels"] == grids[0]["active_voxels"] == 442283
    scene = os.path.join(DATA, "scenes", "cloud_grid.json")
    a, _ = vdbmarch.render(scene, resolution=(32, 18), backend="cpu")
    b, _ = vdbmarch.render(scene, resolution=(32, 18), backend="cpu", density=grid)
    assert np.array_equal(a, b)


def test_a_numpy_array_renders_as_a_grid_and_round_trips():
    n = 24
    x, y, z = np.meshgrid(*[np.arange(n) - (n - 1) / 2] * 3, indexing="ij")
    ball = (x * x + y * y + z * z <= (n / 2 - 2) ** 2).astype(np.float32) * 0.25
    ball[3, 4, 5] = 0.5  # outside the ball
    grid = vdbmarch.grid_from_array(ball, voxel_size=0.1, origin=(-1.15, -1.15, -1.15))
    info = grid.info
    assert info["active_voxels"] == int(np.count_nonzero(ball))
    assert info["value_range"] == (0.25, 0.5)
    assert info["bbox_index"][1][0] - info["bbox_index"][0][0] + 1 <= n
    scene = {"camera": {"position": [0, 0, 5], "lookat": [0, 0, 0], "fov": 30},
             "lights": [{"type": "directional", "direction": [0, 1, 1], "intensity": 3}],
             "medium": {"sigma_s": 2, "sigma_a": 0.1},
             "density": {"type": "sphere", "radius": 1}}
    image, stats = vdbmarch.render(scene, resolution=(16, 16), backend="cpu", density=grid)
    # Through the centre: a chord of 20 voxels (2.0) at density 0.25, sigma_t 2.1.
    assert 1.0 - image[8, 8, 3] == pytest.approx(np.exp(-2.1 * 0.25 * 2.0), rel=0.1)
    assert image[0, 0, 3] == 0.0  # the corner misses the ball
    with pytest.raises(ValueError, match="3-D"):
        vdbmarch.grid_from_array(np.zeros((4, 4), np.float32))


def test_progress_is_reported_and_the_gil_released():
    seen = []
    ticks = []
    stop = threading.Event()

    def other_thread():
        while not stop.is_set():
            ticks.append(1)
            stop.wait(0.001)

    t = threading.Thread(target=other_thread)
    t.start()
    vdbmarch.render(os.path.join(DATA, "scenes", "cloud.json"), resolution=(160, 90),
                    backend="cpu", threads=1, progress=seen.append)
    stop.set()
    t.join()
    assert seen and seen[-1] == pytest.approx(1.0)
    assert all(a <= b for a, b in zip(seen, seen[1:]))
    assert len(ticks) > 5  # Python ran while the render did


def test_ctrl_c_stops_a_render():
    def interrupt(fraction):
        if fraction > 0.1:
            signal.raise_signal(signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        vdbmarch.render(os.path.join(DATA, "scenes", "cloud.json"), resolution=(160, 90),
                        backend="cpu", threads=1, progress=interrupt)
    # A raising callback stops the render too, with its own exception.
    def fail(fraction):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        vdbmarch.render(os.path.join(DATA, "scenes", "cloud.json"), resolution=(64, 36),
                        backend="cpu", progress=fail)


def test_layers_come_back_as_arrays_and_sum_to_rgb():
    path = os.path.join(DATA, "scenes", "cloud_grid.json")
    image, stats = vdbmarch.render(path, resolution=(40, 24), backend="cpu",
                                   aov=["T", "lights", "depth"])
    channels = stats["channels"]
    assert set(channels) >= {"T.R", "T.G", "T.B", "depth.Z", "depth.mean",
                             "light.light0.R", "light.light1.B"}
    assert channels["T.G"].shape == (24, 40) and channels["T.G"].dtype == np.float32
    lights = channels["light.light0.R"] + channels["light.light1.R"]
    assert np.allclose(lights, image[..., 0], rtol=1e-4, atol=1e-6)
    alpha = 1.0 - (channels["T.R"] + channels["T.G"] + channels["T.B"]) / 3.0
    assert np.allclose(alpha, image[..., 3], atol=2e-6)
    with pytest.raises(ValueError, match="--aov: unknown layer 'x'"):
        vdbmarch.render(SPHERE, aov="T,x")


def test_write_png_writes_the_preview(tmp_path):
    image = np.zeros((4, 6, 4), dtype=np.float32)
    image[..., 0] = 1.0
    path = tmp_path / "p.png"
    vdbmarch.write_png(str(path), image)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    assert int.from_bytes(data[16:20], "big") == 6 and int.from_bytes(data[20:24], "big") == 4
    with pytest.raises(Exception, match="does not exist"):
        vdbmarch.write_png(str(tmp_path / "no" / "p.png"), image)
