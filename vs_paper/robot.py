"""Drive a Unitree Go2 with an export, over Unitree's SDK 2 (DDS): ``python -m vs_paper.robot --net eth0 DIR``.

``DIR`` holds ``deploy.json`` + ``policy.onnx`` (vs_paper.export); the control law is
:class:`vs_paper.deploy.DeployedPolicy`, the one sim2sim and the browser page run. The robot is reached
through :class:`vs_paper.go2_link.Go2Link` (DDS with Unitree's message types; why not Unitree's SDK
binding: that module's docstring): the newest LowState, one LowCmd per 2 ms poll (the rate of Unitree's
low-level examples), the remote, and the other writers of rt/lowcmd on the network.

What it does, in order:

1. refuses (exit 2, one line naming the file and the field) a deploy.json with a field it cannot use
   (vs_paper.robot_config), and one that is not ``hardware_ready`` unless ``--sim`` (the robot is
   ``vs_paper.robot_sim``; a policy that is not blind then gets the base velocity from its odometry);
2. waits for the first LowState (2 s at most) and :data:`DISCOVERY_S` for DDS discovery, and refuses
   (exit 2, nothing sent) if anything else writes rt/lowcmd: another controller, or sport mode still on;
3. stands up from the current pose (deploy.json ``start.standup``: to the default pose in duration_s,
   hold hold_s, fixed gains), then hands over to the policy at 50 Hz; the remote's left stick gives
   (vx, vy), the right stick's x the yaw rate, scaled to deploy.json ``command_limits``; a command slower
   than the policy was shown safe (deploy.json ``command_deadband``, from its slow-command check) is sent
   as standing, and the console says so each time that starts and ends;
4. damps (kp = 0, kd = standup kd, the robot sinks down slowly) and exits on: a non-finite action or
   state, no new LowState for :data:`STALE_S`, a joint outside its hard limit (+ :data:`LIMIT_MARGIN`),
   a fall (trunk tilted past 73° once standing), the remote's :data:`E_STOP` button (in LowState's
   wireless_remote or on rt/wirelesscontroller), a second writer on rt/lowcmd, Ctrl-C, SIGTERM or SIGHUP, the
   end of ``--seconds``.

``--dry-run`` reads the state and prints the first commands; it creates no LowCmd writer, so it sends
nothing and is no second writer to a controller that is running.
Exit status: 0 done (``--seconds`` or dry run), 2 refused, 3 damped for a fault, 130 Ctrl-C / SIGTERM / SIGHUP.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from pathlib import Path

import numpy as np

from vs_paper import go2_dds, robot_config
from vs_paper.deploy import (DeployedPolicy, apply_deadband, damping, deadband_text, fallen, read_deploy_json,
                             standup_targets)
from vs_paper.go2_link import Go2Link, motor_slots

STALE_S = 0.050  # [s] no new LowState for longer than this: damp
POLL_S = 0.002  # [s] how often the loop reads the state and checks (the SDK examples' 500 Hz)
STALL_S = 0.010  # [s] a gap this long between two polls: this process was stalled (see Controller.poll)
FIRST_STATE_S = 2.0  # [s] wait for the first LowState at most this long
LIMIT_MARGIN = 0.05  # [rad] beyond deploy.json hard_joint_limits (encoders at a mechanical stop read past it)
E_STOP = "B"  # the remote's button that damps (pressing L2 + B presses it too)
DAMP_HOLD_S = 1.0  # [s] keep commanding damping this long before exiting
DEADZONE = 0.05  # sticks below this read as 0
KEY_BITS = go2_dds.REMOTE_KEY_BITS  # the bit of each of the remote's buttons (Unitree's xKeySwitchUnion)
# [s] after starting, how long DDS discovery gets to announce every other writer of rt/lowcmd before
# the controller concludes there is none (on one host it takes milliseconds; a network, a few SPDP rounds)
DISCOVERY_S = 0.5
WRITERS_EVERY_S = 0.020  # [s] how often the running loop asks discovery for a second writer


def realtime(priority: int, say=print) -> bool:
    """Run this process (and the threads it starts from now on: DDS's, the SDK's) under SCHED_FIFO at
    ``priority`` (1-99), ahead of every normal process on the machine, as a robot's control loop should;
    says why not and returns False where that is not allowed (not root, no CAP_SYS_NICE)."""
    import os

    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return True
    except (PermissionError, OSError, AttributeError) as e:
        say(f"realtime priority {priority} not available ({e}); running at normal priority")
        return False


class Damp(Exception):
    """Stop the policy and damp; the message says why."""


class Refuse(Exception):
    """Do not start: nothing has been sent; the message says why."""


def command_from_sticks(lx: float, ly: float, rx: float, limits: dict) -> np.ndarray:
    """(vx [m/s], vy [m/s], yaw rate [rad/s]) from the remote: ly forward, lx right, rx turn right, each in
    [-1, 1], scaled to deploy.json command_limits (each side to its own bound), a small deadzone."""
    def scale(v, lo, hi):
        v = 0.0 if abs(v) < DEADZONE or not math.isfinite(v) else max(-1.0, min(1.0, v))
        return v * hi if v > 0 else -v * lo
    return np.array([scale(ly, *limits["vx"]), scale(-lx, *limits["vy"]), scale(-rx, *limits["yaw_rate"])])


def signature(state: dict) -> bytes:
    """What tells a new LowState from the last one: its readings and its tick (a Go2's IMU never repeats
    to the last bit at 500 Hz; robot_sim adds a MEMS IMU's noise)."""
    return b"".join(np.asarray(state[k], np.float32).tobytes() for k in ("q", "dq", "quat", "gyro", "acc", "tau")) \
        + int(state.get("tick", 0)).to_bytes(8, "little")


class Controller:
    """The loop: stand up, then the policy at 50 Hz, every check at :data:`POLL_S`; damp on a fault.

    ``link``: a :class:`vs_paper.go2_link.Go2Link` (or a stand-in with the same methods). ``clock``/``sleep``: seconds,
    replaceable in tests. ``log``: per control tick ``t`` (scheduled), ``start``, ``seen`` (when its
    state first arrived), ``sent`` [s, clock], ``phase`` (0 stand-up, 1 policy), ``q`` (the state used),
    ``q_des``, ``kp``, ``kd`` ``[12]`` and ``command`` ``[3]``.
    """

    def __init__(self, policy: DeployedPolicy, link, clock=time.monotonic, sleep=time.sleep, say=print):
        self.policy, self.link, self.cfg = policy, link, policy.cfg
        self.clock, self.sleep, self.say = clock, sleep, say
        self.dt = float(self.cfg["control_dt"])
        lim = np.asarray(self.cfg["hard_joint_limits"], np.float64)
        self.lo, self.hi = lim[:, 0] - LIMIT_MARGIN, lim[:, 1] + LIMIT_MARGIN
        self.names = self.cfg["joint_order"]
        self.log = {k: [] for k in ("t", "start", "seen", "sent", "phase", "q", "q_des", "kp", "kd", "command")}
        self.damped_because, self.damped_at = None, None
        self.state = None
        self.dry = False
        self.stalls = 0  # polls that came more than STALL_S after the previous one
        self._standing = False  # from the hand-over on, a fall damps
        self._held = None  # why the sticks' command is held at standing (deploy.json command_deadband), or None

    def first_state(self) -> dict:
        """The first LowState (and, for a policy that is not blind, odometry), within FIRST_STATE_S."""
        t0, blind = self.clock(), self.cfg["observation"]["blind"]
        while (s := self.link.read()) is None or (not blind and s.get("lin_vel") is None):
            if self.clock() - t0 > FIRST_STATE_S:
                what = "LowState on rt/lowstate" if s is None else "odometry on rt/odommodestate"
                raise Damp(f"no {what} within {FIRST_STATE_S:.0f} s: is the robot on this network interface, "
                           "powered, and in low-level mode (sport mode off)?"
                           + ("" if s is None else " This policy is not blind: it needs the base velocity, "
                              "which only vs_paper.robot_sim sends in low-level mode; use a blind export"))
            self.sleep(POLL_S)
        return s

    def _check(self, s: dict) -> None:
        for k in ("q", "dq", "quat", "gyro"):
            if not np.all(np.isfinite(s[k])):
                raise Damp(f"non-finite {k} in LowState: {np.asarray(s[k]).tolist()}")
        if self._standing and fallen(s["quat"]):
            raise Damp("the trunk tilted past 73 degrees: fallen")
        out = np.flatnonzero((s["q"] < self.lo) | (s["q"] > self.hi))
        if out.size:
            j = int(out[0])
            raise Damp(f"joint {self.names[j]} at {s['q'][j]:.3f} rad, outside its limits "
                       f"[{self.lo[j] + LIMIT_MARGIN:.3f}, {self.hi[j] - LIMIT_MARGIN:.3f}] (+-{LIMIT_MARGIN} rad)")

    def poll(self, now: float) -> None:
        """Read the state and the remote; raise :class:`Damp` on a fault.

        The state's age counts only time this loop was running: after a stall of this process (the
        machine descheduled it; counted in ``stalls``) it is measured from the stall's end, since while
        stalled the loop could not have seen a new state even if the robot sent one."""
        if now - self._last_poll > STALL_S:
            self.stalls += 1
            self._seen = max(self._seen, now - POLL_S)
        self._last_poll = now
        s = self.link.read()
        if s is not None and (sig := signature(s)) != self._sig:
            self._check(s)
            self.state, self._sig, self._seen = s, sig, now
        elif now - self._seen > STALE_S:
            raise Damp(f"no new LowState for {1e3 * (now - self._seen):.0f} ms (limit {1e3 * STALE_S:.0f} ms)")
        lx, ly, rx, _, keys = self.link.remote()
        if int(keys) >> KEY_BITS[E_STOP] & 1:
            raise Damp(f"the remote's {E_STOP} button")
        self.sticks = (lx, ly, rx)
        if now - self._writers_checked >= WRITERS_EVERY_S:
            self._writers_checked = now
            if others := self.link.other_writers():
                raise Damp(f"a second writer on rt/lowcmd ({'; '.join(others)}): another controller, or sport "
                           "mode back on; the robot now gets two streams of commands. Stop it before restarting")

    def no_other_writer(self, t0: float) -> None:
        """Wait until :data:`DISCOVERY_S` after ``t0`` has passed; raise :class:`Refuse` as soon as
        discovery shows anything but this controller writing rt/lowcmd."""
        while True:
            if others := self.link.other_writers():
                raise Refuse(f"something else writes rt/lowcmd ({'; '.join(others)}): another controller, or "
                             "sport mode still on (switch it off in Unitree's app). Nothing was sent")
            if self.clock() - t0 >= DISCOVERY_S:
                return
            self.sleep(POLL_S)

    def command(self, k: int, standup) -> tuple:
        """Tick ``k``'s (q_des, kp, kd, command, phase): the stand-up's row k, then the policy."""
        q_des, kp, kd = standup
        if k < len(q_des):
            return q_des[k], kp, kd, np.zeros(3), 0
        if k == len(q_des):
            self.policy.reset()  # hand-over: a zero previous action, as in training
            self._standing = True
            self.say("robot: stood up; the policy has the robot (remote: left stick walks, "
                     f"right stick turns, {E_STOP} damps); command deadband: {deadband_text(self.cfg['command_deadband'])}")
        cmd, held = apply_deadband(self.cfg, command_from_sticks(*self.sticks, self.cfg["command_limits"]))
        if bool(held) != bool(self._held):  # said when holding starts and ends, not every tick
            self.say(f"robot: {held}" if held else "robot: the command is back in the policy's safe band: walking")
        self._held = held
        try:
            out = self.policy.from_sensors(self.state, cmd)
        except FloatingPointError as e:
            raise Damp(f"policy: {e}") from None
        return out["q_target"], out["kp"], out["kd"], cmd, 1

    def run(self, seconds: float | None = None, dry_run: int = 0) -> int:
        """Stand up and walk until a fault, the end of ``seconds`` of policy, or Ctrl-C; ``dry_run`` > 0:
        print that many commands and send none. Returns the exit status (module docstring)."""
        self.dry = bool(dry_run)
        t0 = self.clock()
        try:
            s = self.first_state()
            self._check(s)
            self.no_other_writer(t0)
            s = self.link.read() or s  # the newest state: the stand-up starts from the pose of now
            self._check(s)
            self.state, self._sig, self._seen = s, signature(s), self.clock()
            self._last_poll = self._writers_checked = self._seen
            self.sticks = (0.0, 0.0, 0.0)
            standup = standup_targets(s["q"], self.cfg)
            n_stop = len(standup[0]) + (int(round(seconds / self.dt)) if seconds is not None else 1 << 62)
            if dry_run:
                return self._dry_run(standup, dry_run)
            self.say(f"robot: standing up from the current pose ({len(standup[0]) * self.dt:.1f} s)")
            k, next_t = 0, self.clock()
            grid0 = next_t  # polls on a POLL_S grid from the first tick on, so LowCmd leaves at 500 Hz
            while k < n_stop:
                now = self.clock()
                self.poll(now)
                if now >= next_t:
                    seen = self._seen
                    q_des, kp, kd, cmd, phase = self.command(k, standup)
                    self.link.send(q_des, kp, kd)
                    last = q_des, kp, kd
                    self._record(next_t, now, seen, q_des, kp, kd, cmd, phase)
                    k += 1
                    next_t += self.dt
                    if now - next_t > self.dt:  # a stall of more than a tick: skip, don't catch up
                        next_t = now + self.dt
                else:  # between ticks, the same command again: Unitree's examples write one every 2 ms
                    self.link.send(*last)
                # the grid point after the one nearest to this poll (a poll a little early or late, or a
                # tick between two grid points, does not shift the grid or skip a point)
                poll_at = grid0 + (round((now - grid0) / POLL_S) + 1) * POLL_S
                self.sleep(max(0.0, min(next_t, poll_at) - self.clock()))
            self.say(f"robot: {seconds} s of policy done "
                     f"({self.stalls} stalls of this process over {STALL_S * 1e3:.0f} ms)")
            self.damp("end of --seconds")
            return 0
        except Refuse as e:
            self.damped_because = f"refused: {e}"
            self.say(f"robot: refused: {e}")
            return 2
        except Damp as e:
            self.damp(str(e))
            return 3
        except KeyboardInterrupt:
            self.damp("Ctrl-C")
            return 130
        except Exception as e:  # a bug or a DDS error: still damp before the traceback
            self.damp(f"{type(e).__name__}: {e}")
            raise

    def _record(self, t, start, seen, q_des, kp, kd, cmd, phase) -> None:
        for key, v in (("t", t), ("start", start), ("seen", seen), ("sent", self.clock()), ("phase", phase),
                       ("q", self.state["q"]), ("q_des", q_des), ("kp", kp), ("kd", kd), ("command", cmd)):
            self.log[key].append(np.array(v, np.float64))

    def _dry_run(self, standup, n: int) -> int:
        q_des, kp, kd = standup
        s = self.state
        def r(v, n=3):  # float32 prints long
            return np.round(np.asarray(v, np.float64), n).tolist()
        self.say(f"robot: dry run, nothing is sent. State: q = {r(s['q'])} rad, quat = {r(s['quat'])}")
        for k in range(min(n, len(q_des))):
            self.say(f"  stand-up command {k + 1}: q_des = {r(q_des[k])}, kp = {kp[0]:g}, "
                     f"kd = {kd[0]:.3f}")
        out = self.policy.from_sensors(s, np.zeros(3))
        self.say(f"  policy on this state: q_target = {r(out['q_target'])}, kp = {r(out['kp'], 1)}")
        return 0

    def damp(self, why: str) -> None:
        """Command damping (kp = 0, kd = standup kd, q_des = the last q) for :data:`DAMP_HOLD_S`
        (a dry run only says so: it sends nothing, ever)."""
        self.damped_because, self.damped_at = why, self.clock()
        if self.dry:
            self.say(f"robot: stopped ({why}); dry run, nothing sent")
            return
        kp, kd = damping(self.cfg)
        q = self.state["q"] if self.state is not None else np.asarray(self.cfg["default_joint_pos"])
        self.link.send(q, kp, kd)
        self.say(f"robot: DAMPING ({why})")
        t_end = self.clock() + DAMP_HOLD_S
        while self.clock() < t_end:
            try:
                self.link.send(q, kp, kd)
                self.sleep(POLL_S)
            except KeyboardInterrupt:  # a second Ctrl-C: the SDK keeps re-sending damping until exit
                break


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m vs_paper.robot", description=__doc__.split("\n")[0],
                                epilog=f"e-stop: the remote's {E_STOP} button, or Ctrl-C, damps the motors")
    p.add_argument("export", help="folder with deploy.json and policy.onnx, e.g. data/export/PLS_blind")
    p.add_argument("--net", required=True, help="network interface to the robot (eth0; lo for robot_sim)")
    p.add_argument("--sim", action="store_true",
                   help="the robot is vs_paper.robot_sim: allow a non-hardware-ready export, read odometry")
    p.add_argument("--dry-run", action="store_true", help="read the state, print the first commands, send none")
    p.add_argument("--seconds", type=float, default=None, help="damp and exit after this long [s] of policy")
    p.add_argument("--log", default=None, help="write the control ticks to this .npz")
    p.add_argument("--realtime", type=int, default=0, metavar="PRIORITY",
                   help="run under SCHED_FIFO at this priority (1-99; needs root), ahead of other processes")
    a = p.parse_args(argv)
    deploy_json = Path(a.export) / "deploy.json"
    try:
        cfg = read_deploy_json(a.export)
        robot_config.check(cfg, deploy_json)
        motor_slots(cfg)
        if not cfg.get("hardware_ready") and not a.sim:
            why = "; ".join(cfg.get("hardware_not_ready_because") or ["?"])
            raise ValueError(f"{deploy_json} is not hardware_ready ({why}). Only with --sim against "
                             "vs_paper.robot_sim")
        policy = DeployedPolicy(a.export, threads=1)  # the ONNX file, its checksum, its layouts
    except (ValueError, FileNotFoundError) as e:
        print(f"robot: refused: {e}", file=sys.stderr)
        return 2
    if a.sim and a.net != "lo":
        print(f"robot: --sim on {a.net}: make sure the robot there is vs_paper.robot_sim", file=sys.stderr)
    if a.realtime:
        realtime(a.realtime, say=lambda m: print(f"robot: {m}", file=sys.stderr))
    link = Go2Link(a.net, cfg, odometry=a.sim and not cfg["observation"]["blind"], write=not a.dry_run)
    ctl = Controller(policy, link, say=lambda m: print(m, flush=True))
    # SIGTERM (systemd, kill) and SIGHUP (the terminal or ssh session closed) damp like Ctrl-C; by default
    # either would end the process on the spot, the robot left with the last command it got
    old = {sig: signal.signal(sig, signal.default_int_handler) for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        rc = ctl.run(a.seconds, dry_run=3 if a.dry_run else 0)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    if a.log:
        np.savez(a.log, **{k: np.asarray(v) for k, v in ctl.log.items()}, stalls=ctl.stalls,
                 damped_because=np.str_(ctl.damped_because or ""), damped_at=np.float64(ctl.damped_at or np.nan),
                 crc_dropped=np.int64(getattr(link, "crc_dropped", 0)))
    return rc


if __name__ == "__main__":
    sys.exit(main())
