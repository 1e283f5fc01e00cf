"""Rendering of the Gymnasium environments (:mod:`mppidock.envs.docking`): ``rgb_array`` and
``human`` frames of the PyBullet top view (docs/gym.md)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class RenderMixin:
    """``render()`` for :class:`~mppidock.envs.docking.DockingEnv`: it uses the environment's
    ``render_mode``, ``loop``, ``config``, ``metadata``, ``_last_obs`` and keeps ``_renderer``
    (the PyBullet backend) and ``_window`` (a matplotlib window in ``human`` mode)."""

    def render(self):
        """``rgb_array``: the top view of ``mppidock run --video`` (PyBullet's software
        renderer, 480 x 360, time stamped); ``human``: the same frame in a window."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode; make the environment with "
                            "render_mode='rgb_array' or 'human'")
            return None
        if self.loop is None:
            raise RuntimeError("call reset() before render()")
        frame = self._frame()
        if self.render_mode == "rgb_array":
            return frame
        import matplotlib.pyplot as plt

        if self._window is None:
            plt.ion()
            fig, ax = plt.subplots(figsize=(6.4, 4.8))
            ax.set_axis_off()
            self._window = (fig, ax.imshow(frame))
        else:
            self._window[1].set_data(frame)
        self._window[0].canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def _frame(self) -> np.ndarray:
        from mppidock.sim.video import _stamp, render_frame

        if self._renderer is None:
            from mppidock.sim.pybullet_backend import PyBulletBackend

            self._renderer = PyBulletBackend(self.loop.sim.world, self.config.vessel,
                                             self.loop.config.lidar)
        frame = render_frame(self._renderer, self._last_obs.state, camera="top")
        return _stamp(frame, f"t = {self._last_obs.t:.1f} s")

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
