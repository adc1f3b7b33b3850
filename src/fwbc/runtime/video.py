"""A loop subscriber that films an episode: one camera (by default one that follows the robot) at
15 Hz, with the estimated and the true contact force at the hand and the stage overlaid, written as
H.264 mp4 with PyAV (LeRobot's own video stack)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fwbc.interaction import WrenchProjector
from fwbc.robot.interface import POLICY_HZ


class VideoLog:
    """`camera`: a camera of the model ("third", "base", "hand"), or "track" — a camera that follows
    the robot's base from behind and above (the fixed third-person camera does not see every scene)."""

    def __init__(self, path: str | Path, camera: str = "track", image_px: int = 320, f_max_n: float = 40.0):
        self.path, self.camera, self.px, self.f_max_n = Path(path), camera, int(image_px), f_max_n

    def on_episode_start(self, loop) -> None:
        import mujoco

        self.loop = loop
        self.renderer = mujoco.Renderer(loop.world.model, self.px, self.px)
        self.cam = self.camera
        if self.camera == "track":
            self.cam = mujoco.MjvCamera()
            self.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            self.cam.trackbodyid = loop.world.model.body("base").id
            self.cam.distance, self.cam.elevation, self.cam.azimuth = 3.5, -25.0, 30.0
        self.proj = WrenchProjector()
        self.frames: list[np.ndarray] = []
        self.names = getattr(loop.task, "stage_names", ())

    def on_tick(self, d) -> None:
        if not self.loop.frame_due:
            return
        self.renderer.update_scene(self.loop.world.data, camera=self.cam)
        img = self.renderer.render().copy()
        f_true = float(np.linalg.norm(d.gt.wrench_ee[:3])) if d.gt is not None else float("nan")
        f_est = float("nan")
        if d.estimate is not None and d.estimate.valid:
            f_est = float(np.linalg.norm(self.proj.step(d.sample.arm_q, d.estimate.tau_ext_nm)[0][:3]))
        stage = f"stage {d.stage}/5" + (f" ({self.names[d.stage - 1]})" if d.stage and self.names else "")
        self.frames.append(self._overlay(img, f_est, f_true, f"t {d.t_s:4.1f} s  {stage}"))

    def _overlay(self, img: np.ndarray, f_est: float, f_true: float, text: str) -> np.ndarray:
        from PIL import Image, ImageDraw

        im = Image.fromarray(img)
        dr = ImageDraw.Draw(im)
        w = self.px
        dr.rectangle([0, 0, w, 34], fill=(0, 0, 0))
        dr.text((4, 2), text, fill=(255, 255, 255))
        for row, (name, f, col) in enumerate((("est", f_est, (255, 140, 0)), ("true", f_true, (80, 200, 255)))):
            y = 14 + 10 * row
            val = 0.0 if not np.isfinite(f) else min(f / self.f_max_n, 1.0)
            dr.rectangle([40, y, 40 + int(val * (w - 110)), y + 7], fill=col)
            label = "n/a" if not np.isfinite(f) else f"{f:5.1f} N"
            dr.text((4, y - 2), name, fill=col)
            dr.text((w - 64, y - 2), label, fill=col)
        return np.asarray(im)

    def on_episode_end(self, loop, result) -> None:
        self.renderer.close()
        if not self.frames:
            return
        write_mp4(self.path, self.frames, fps=15)


def write_mp4(path: Path, frames: list[np.ndarray], fps: int = POLICY_HZ) -> Path:
    import av

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.mp4")
    with av.open(str(tmp), mode="w") as out:
        stream = out.add_stream("libx264", rate=fps)
        stream.height, stream.width = frames[0].shape[:2]
        stream.pix_fmt = "yuv420p"
        for f in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(f, format="rgb24")):
                out.mux(packet)
        for packet in stream.encode():
            out.mux(packet)
    tmp.replace(path)
    return path
