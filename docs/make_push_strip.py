"""Frame strip of one push: the zero residual (nominal gait) against a trained policy.

    MUJOCO_GL=egl python docs/make_push_strip.py --policy default --impulse 18 --direction forward \
        [--phase 0.25] [--out out/push_strip.png]

Same env, seed, gait phase and push for both rows; frames about every 0.25 s from the push on
(on the 20 ms policy-step grid: +0.26, +0.50, +0.76 s, ...; each titled with its own time, and
after a fall the last frame repeats); the verdict (falls / recovers) is the protocol's, no fall
within 3 s of the push.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

from mahru_gym.envs.scenarios import phase_crossed, push_force  # noqa: E402
from mahru_gym.evaluation import DIRECTIONS  # noqa: E402
from mahru_gym.plots import pyplot  # noqa: E402
from mahru_gym.policies import ZeroResidual, load_policy  # noqa: E402


def frames(env, ctrl, impulse, direction, phase, n=8, every_s=0.25):
    u = env.unwrapped
    obs, info = env.reset(seed=0)
    renderer = mujoco.Renderer(u.model, 360, 320)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = u.session.root_body
    cam.distance, cam.azimuth, cam.elevation = (
        2.6,
        90.0 + math.degrees(DIRECTIONS[direction]),
        -10.0,
    )
    prev, pushed, out, next_t, fell_at = info["gait_phase"], None, [], None, None
    while len(out) < n:
        obs, _, term, trunc, info = env.step(ctrl.predict(obs)[0])
        ph = info["gait_phase"]
        ended = term or trunc  # (a push can no longer be scheduled)
        if pushed is None and not ended and u.sim_time >= 4.0 and phase_crossed(prev, ph, phase):
            u.schedule_push(push_force(impulse, DIRECTIONS[direction], 0.1), 0.1)
            pushed = next_t = u.sim_time
        prev = ph
        if next_t is not None and u.sim_time >= next_t - 1e-9:
            renderer.update_scene(u.data, cam)
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            out.append((u.sim_time - pushed, renderer.render().copy()))
            next_t += every_s
        if term or trunc:
            fell_at = u.sim_time - pushed if (term and pushed is not None) else None
            break
    while len(out) < n:  # after a fall: repeat the last frame
        out.append((out[-1][0], out[-1][1]))
    # the verdict is the protocol's: no fall within 3 s of the push (the strip may end earlier)
    while fell_at is None and not (term or trunc) and u.sim_time < pushed + 0.1 + 3.0:
        obs, _, term, trunc, info = env.step(ctrl.predict(obs)[0])
        if term:
            fell_at = u.sim_time - pushed
    renderer.close()
    return out, fell_at


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--policy", default="default")
    p.add_argument("--impulse", type=float, default=20.0)
    p.add_argument("--direction", default="left", choices=sorted(DIRECTIONS))
    p.add_argument("--phase", type=float, default=0.25)
    # (not a committed figure's name: a run with no --out must not replace one)
    p.add_argument("--out", type=Path, default=Path("out/push_strip.png"))
    a = p.parse_args()
    policy = load_policy(a.policy)
    env = policy.make_env(
        pushes=False,
        randomize=False,
        terrain_amplitude_m=0.0,
        command=(0.2, 0.0, 0.0),
        episode_s=12.0,
    )
    rows = [("zero residual (nominal gait)", ZeroResidual(env)), (f"policy '{a.policy}'", policy)]
    plt = pyplot()
    fig, axes = plt.subplots(2, 8, figsize=(16, 4.6))
    for r, (name, ctrl) in enumerate(rows):
        imgs, fell = frames(env, ctrl, a.impulse, a.direction, a.phase)
        for c, (t, img) in enumerate(imgs):
            ax = axes[r, c]
            ax.imshow(img)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"t = {t:+.2f} s", fontsize=8)
        verdict = f"falls {fell:.1f} s after the push" if fell is not None else "recovers"
        axes[r, 0].set_ylabel(f"{name}\n{verdict}", fontsize=9)
    where = f"to the {a.direction}" if a.direction in ("left", "right") else a.direction
    fig.suptitle(f"{a.impulse:g} N s push {where} (0.1 s, gait phase {a.phase})")
    fig.tight_layout()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=80)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
