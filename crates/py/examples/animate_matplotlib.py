"""A RunResult's frames as a matplotlib animation: XPBD's rope over 3 s, saved as a GIF
with matplotlib's Pillow writer. `result.positions` is (frames, nodes, dim), one frame
every 10 ms by default (`record_every` steps otherwise), at `result.frame_time_s`."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402

import springbench  # noqa: E402

result = springbench.run(springbench.Scene.rope(), "xpbd", dt=0.01, iterations=20, horizon=3, stop_at_rest=False)
frames = result.positions
fig, ax = plt.subplots(figsize=(6, 3))
ax.set_xlim(frames[..., 0].min() - 0.05, frames[..., 0].max() + 0.05)
ax.set_ylim(frames[..., 1].min() - 0.05, frames[..., 1].max() + 0.05)
ax.set_aspect("equal")
(line,) = ax.plot(frames[0, :, 0], frames[0, :, 1], "o-")
title = ax.set_title("")


def update(i):
    line.set_data(frames[i, :, 0], frames[i, :, 1])
    title.set_text(f"xpbd 20 it, t = {result.frame_time_s[i]:.2f} s")
    return line, title


# Every 4th frame (40 ms) at 25 fps: real time.
animation = FuncAnimation(fig, update, frames=range(0, len(frames), 4), interval=40)
animation.save("xpbd-matplotlib.gif", writer=PillowWriter(fps=25))
