"""The ``plant`` node: the 8-DOF vehicle on ROS topics, and the simulation clock.

Publishes every control period, all stamped with the same simulation time t_k, in this
order: ``/clock`` (rosgraph_msgs/Clock), ``/vsc/odom`` (nav_msgs/Odometry), ``/vsc/imu``
(sensor_msgs/Imu), ``/vsc/joint_states`` (sensor_msgs/JointState). Subscribes
``/vsc/brake_torque`` (sensor_msgs/JointState, effort [N m] per wheel name).

The messages are built as bytes from templates (:mod:`vsc_plant.wire`) and the brake torque
is subscribed raw: the same messages on the wire, without rclpy's per-field conversion.

Message contents (SI, REP-103 axes, REP-105 frames). ``base_link`` is the road-plane
vehicle frame at the CoM (yaw only: ISO 8855's intermediate axis system, the axes of the
model's u, v, r); the sprung mass rolls relative to it by the joint ``body_roll``:

* Odometry: ``header.frame_id = odom``, ``child_frame_id = base_link``; pose = CoM position
  (x, y, 0) and orientation q_z(psi); twist in base_link: linear (u, v, 0), angular (0, 0, r).
* Imu (``base_link``): an ideal, roll-compensated sensor at the CoM: orientation q_z(psi),
  angular velocity (0, 0, r), linear acceleration (a_x, a_y, g) with a_x = u_dot - r v,
  a_y = v_dot + r u (specific force, so +g on z, REP-145).
* JointState: ``steering_wheel`` (position = steering-wheel angle, velocity = its rate),
  ``steer_fl``, ``steer_fr`` (position = road-wheel angles including roll and compliance
  steer; velocity = the steering-wheel rate over the steering ratio, without their rates),
  ``wheel_fl`` ... ``wheel_rr`` (position = wheel rotation angle wrapped to (-pi, pi],
  velocity = spin rate [rad/s], effort = brake torque applied [N m]), ``body_roll``
  (position = roll angle phi, right-hand about x, leaning right > 0; velocity = phi_dot).
  Efforts other than the wheels' are 0 (not modelled).

Up to December 2026 the orientations were q_z(psi) q_x(phi) and the angular velocities
(phi_dot, 0, r): an orientation of the rolled body with vectors in the road-plane axes, which
a consumer that rotates the IMU's vectors by its orientation gets wrong by the roll angle.

Modes (parameter ``mode``):

``lockstep``
    After publishing the state at t_k the plant waits for the brake torque stamped t_k,
    then integrates to t_{k+1}. An answer that does not come within ``lockstep_timeout``
    (wall-clock seconds) is a miss: zero torque is applied, the miss is counted and logged.
    While no node publishes ``/vsc/brake_torque`` the plant does not wait (it runs open loop
    with zero torque), so it runs alone as fast as it can. Deterministic.
``realtime``
    A wall-clock timer at the control period; each tick applies the newest brake torque
    received (newest by stamp: an answer older than the one applied, or to a state not yet
    published, is refused and counted). When the newest answers a state more than
    ``brake_timeout`` of simulation time old (the allocator died or stalled), zero torque is
    applied and the period counted (``stale_brake_ticks`` on /diagnostics). An answer to the
    newest state fixes the torque of the next period, so the plant integrates that period as
    soon as it arrives and serializes the state's messages, and the tick only sends them: the
    same messages, with the RK4 step, the state's outputs and the serialization moved out of
    the time between the tick and its state.
    Simulation time is held to the wall clock. A tick that comes more than a period late
    makes rcl's timer drop the ticks that fell due meanwhile; the plant then integrates
    every one of those periods too (the same rules for the torque in each) and publishes
    the newest state only, as a simulator that overran sends no stale frames. Those ticks
    are counted (``skipped_ticks``). Beyond ``max_catch_up`` of wall time the rest is not
    integrated: simulation time then falls behind the wall clock, counted
    (``lost_periods``) and logged. The default, 0.04 s, stays below the controller's
    ``state_timeout`` and the allocator's ``watchdog_timeout`` (0.05 s): a larger catch-up
    makes ``/clock`` jump by more than they accept, and they restart as after an outage.

The node ends by itself after ``duration`` seconds of simulation time (0: runs until
stopped). All parameters are declared with descriptors; a bad value is refused before
anything runs.
"""
from __future__ import annotations

import itertools
import math
import time
from collections import deque
from typing import Callable

from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState

from vsc_plant import interface as itf
from vsc_plant import wire
from vsc_plant.driver import SPEED_SPECS, STEER_SPECS, SteerInput
from vsc_plant.paramspec import ParameterError, ParamSpec
from vsc_plant.ros_common import (STREAM_QOS, DiagnosticsReporter, LogThrottle, declare,
                                  declare_vehicle, main_for)
from vsc_plant.sim import SIM_SPECS, PlantSim, SimConfig
from vsc_plant.vehicle import G

_P = ParamSpec
NODE_SPECS: tuple[ParamSpec, ...] = (
    _P('mode', 'lockstep', 'lockstep: wait for the brake torque answering each state; '
       'realtime: a wall-clock timer', choices=('lockstep', 'realtime')),
    _P('control_period', 0.001, 'period of the published state (a whole number of dt)', 's',
       0.0, 1.0, lo_open=True),
    _P('duration', 10.0, 'simulation time after which the node ends (0: until stopped)', 's',
       0.0, 1e7),
    _P('brake_timeout', 0.05, 'realtime: a newest brake torque older than this (simulation '
       'time since the state it answers) is dropped and zero torque applied, as a hydraulic '
       'unit releases when its commands stop', 's', 0.0, 60.0, lo_open=True),
    _P('max_catch_up', 0.04, 'realtime: after a late tick, the wall time of missed periods '
       'still integrated (the newest state alone published); beyond it simulation time falls '
       'behind the wall clock (counted, logged). 0: never catch up', 's', 0.0, 60.0),
    _P('lockstep_timeout', 1.0, 'wall time to wait for a brake torque answer before applying '
       'zero torque and counting a miss', 's', 0.0, 60.0, lo_open=True),
    _P('peer_wait', 10.0, 'wall time to wait at start-up for the brake-torque publisher and '
       'the state subscribers to be matched (both modes)', 's', 0.0, 600.0),
    _P('expected_subscribers', 1, 'lockstep starts once /vsc/odom and /vsc/joint_states have '
       'this many subscribers (/clock and /vsc/imu one) and /vsc/brake_torque a publisher',
       '', 0, 100),
    _P('autostart', True, 'start stepping by itself; false: wait for start() (vsc_run uses '
       'this to start once the recorder is matched)'),
)


WATCH_PERIOD = 0.002     # s (wall): lockstep start-up, timeout and free-running tick
FREE_RUN_BURST = 5       # control periods per tick when no brake publisher is matched


def next_call_ns(timer) -> int:
    """Steady time [ns] of an rcl timer's next call (on its grid of whole periods)."""
    return time.monotonic_ns() + (timer.time_until_next_call() or 0)


def periods_between(next_ns: int, previous_ns: int, period_ns: float) -> int:
    """Periods of a timer's grid from one next-call time to the next, at least 1: 1 when no
    tick was dropped; rcl's timer drops the ticks that fall due while one is late (it sets
    its next call to the next period still ahead), so after a late tick it is more."""
    return max(round((next_ns - previous_ns) / period_ns), 1)


class PlantNode(Node):
    """ROS wrapper of :class:`vsc_plant.sim.PlantSim` (see the module docstring)."""

    def __init__(self, *, node_name: str = 'plant', **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        node_params = declare(self, NODE_SPECS)
        sim_params = declare(self, SIM_SPECS)
        steer_params = declare(self, STEER_SPECS, prefix='steer.')
        speed_params = declare(self, SPEED_SPECS, prefix='speed.')
        vehicle = declare_vehicle(self)
        config = SimConfig.from_params(sim_params)
        ratio = node_params['control_period'] / config.dt
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ParameterError(
                f"parameter 'control_period': {node_params['control_period']} s is not a whole "
                f'number of integration steps dt = {config.dt} s')
        self.steps_per_period = int(round(ratio))
        self.mode = node_params['mode']
        self.duration = node_params['duration']
        self.timeout = node_params['lockstep_timeout']
        self.brake_timeout_ns = round(node_params['brake_timeout'] * 1e9)
        self.stale_brakes = 0    # realtime: periods with the newest brake torque too old
        #: realtime: ticks the timer dropped because a tick came late (their periods were
        #: integrated, their states not published), and periods not integrated at all
        #: (beyond ``max_catch_up``: simulation time behind the wall clock by that many)
        self.skipped_ticks = 0
        self.lost_periods = 0
        self._period_ns = round(node_params['control_period'] * 1e9)
        self._max_catch_up = round(node_params['max_catch_up'] * 1e9) // self._period_ns
        self._next_due_ns = 0    # realtime: the timer's next tick [steady ns], at the last one
        self._ahead = False      # realtime: the next period is integrated, its state not out
        self._prepared: tuple[int, tuple[bytes, ...]] | None = None  # (k, its state's messages)
        self._brake_stale = False
        self.peer_wait = node_params['peer_wait']
        self.expected_subscribers = node_params['expected_subscribers']
        self._go = node_params['autostart']
        self.sim = PlantSim(vehicle, config, SteerInput.from_params(steer_params), speed_params)
        self.ratio = vehicle.steering_ratio

        self.done = Future()
        self.misses = 0          # lockstep answers that did not come in time
        self.rejected = 0        # brake messages refused (bad content or stale stamp)
        self._log_due = LogThrottle(1.0).due    # per kind of refusal: content, stamp
        self.k = 0               # control periods completed
        self._awaiting: int | None = None    # stamp [ns] whose brake answer we wait for
        self._sent_wall = 0.0
        self._sent: dict[int, float] = {}    # stamp [ns] -> wall time its state was sent
        self._newest = (0.0, 0.0, 0.0, 0.0)  # realtime: newest valid torque
        self._newest_stamp = -1
        #: wall-clock seconds from publishing a state to receiving the brake torque answering
        #: it (the loop latency, late answers included; the last 100,000 answers), and in
        #: realtime mode the ticks at which the answer to the previous state had not arrived
        self.latencies: deque[float] = deque(maxlen=100_000)
        self.late_answers = 0
        #: called (no arguments) after each brake answer has been taken: once it is held for
        #: the next tick (realtime), or once the next state is out (lockstep). ``vsc_run``
        #: records here, so that recording runs while the loop waits instead of inside its
        #: latency (:meth:`vsc_bringup.recorder.Recorder.poll`).
        self.after_answer: Callable[[], object] | None = None
        self._started = False
        self._stop_requested = False
        self._start_wall = time.monotonic()

        self.pub_clock = self.create_publisher(ClockMsg, itf.CLOCK, STREAM_QOS)
        self.pub_odom = self.create_publisher(Odometry, itf.ODOM, STREAM_QOS)
        self.pub_imu = self.create_publisher(Imu, itf.IMU, STREAM_QOS)
        self.pub_joints = self.create_publisher(JointState, itf.JOINT_STATES, STREAM_QOS)
        self.sub_brake = self.create_subscription(JointState, itf.BRAKE_TORQUE, self._on_brake,
                                                  STREAM_QOS, raw=True)
        self._init_messages()
        self.diagnostics = DiagnosticsReporter(
            self, 'lockstep and inputs',
            lambda: {'periods': self.k, 'sim_time_s': round(self.sim.t, 6),
                     'missed_answers': self.misses, 'refused_brake_messages': self.rejected,
                     'stale_brake_ticks': self.stale_brakes, 'late_answers': self.late_answers,
                     'skipped_ticks': self.skipped_ticks, 'lost_periods': self.lost_periods,
                     **self.recent_latency_ms()},
            faults=('missed_answers', 'refused_brake_messages', 'stale_brake_ticks',
                    'lost_periods'),
            stamp_ns=lambda: round(self.sim.t * 1e9))
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        if self.mode == 'realtime':
            period = node_params['control_period']
            self._timer = self.create_timer(period, self._on_realtime_tick, clock=wall)
        else:
            self._timer = self.create_timer(WATCH_PERIOD, self._on_lockstep_watch, clock=wall)
        self.get_logger().info(
            f'{vehicle_name(self)}: mode {self.mode}, dt {config.dt} s, control period '
            f"{node_params['control_period']} s, duration {self.duration or 'unbounded'} s")

    def recent_latency_ms(self, n: int = 1000) -> dict[str, float]:
        """p50 and p99 of the last ``n`` loop latencies [ms] (for /diagnostics)."""
        count = len(self.latencies)
        if count == 0:
            return {}
        recent = sorted(itertools.islice(self.latencies, max(count - n, 0), count))
        return {'latency_p50_ms': round(1e3 * recent[len(recent) // 2], 3),
                'latency_p99_ms': round(1e3 * recent[int(0.99 * (len(recent) - 1))], 3)}

    # ---- messages (templates built once, numbers filled in per step: vsc_plant.wire) -----
    def _init_messages(self) -> None:
        self._wheel_names = list(itf.WHEELS)
        self.enc_clock = wire.clock_encoder()
        self.enc_odom = wire.odometry_encoder(itf.ODOM_FRAME, itf.BASE_FRAME)
        self.enc_imu = wire.imu_encoder(itf.BASE_FRAME)
        self.enc_joints = wire.joint_state_encoder(
            itf.BASE_FRAME, list(itf.PLANT_JOINTS))

    def publish_state(self) -> None:
        """Publish clock, odometry, IMU and joint states for the current simulation time."""
        prepared, self._prepared = self._prepared, None
        if prepared is not None and prepared[0] == self.k:
            clock, odom, imu, joints = prepared[1]
        else:
            clock, odom, imu, joints = self.state_messages()
        self.pub_clock.publish(clock)
        self.pub_odom.publish(odom)
        self.pub_imu.publish(imu)
        self.pub_joints.publish(joints)

    def state_messages(self) -> tuple[bytes, bytes, bytes, bytes]:
        """The serialized clock, odometry, IMU and joint-state messages of the current
        simulation state (the brake torque reported is the one applied over the period that
        led to it)."""
        sim = self.sim
        x = sim.state
        t = sim.t
        out = sim.outputs()
        sec, nsec = divmod(round(t * 1e9), 1_000_000_000)
        clock = self.enc_clock.encode(sec, nsec)

        psi = x[2]
        qz, qw = math.sin(0.5 * psi), math.cos(0.5 * psi)      # q_z(psi): base_link is yaw only
        # pose (x, y, 0), q; twist: linear (u, v, 0), angular (0, 0, r)
        odom = self.enc_odom.encode(
            sec, nsec, x[0], x[1], 0.0, 0.0, 0.0, qz, qw, x[3], x[4], 0.0, 0.0, 0.0, x[5])
        # orientation q, angular velocity as the twist, specific force (a_x, a_y, g)
        imu = self.enc_imu.encode(sec, nsec, 0.0, 0.0, qz, qw, 0.0, 0.0, x[5], out.ax, out.ay, G)

        sw = sim.steer.angle(t)
        sw_rate = sim.steer.rate_at(t)
        rate = sw_rate / self.ratio
        b = sim.brake
        joints = self.enc_joints.encode(
            sec, nsec,
            sw, out.steer[0], out.steer[1], *sim.wheel_angles, x[6],     # position
            sw_rate, rate, rate, x[8], x[9], x[10], x[11], x[7],         # velocity
            0.0, 0.0, 0.0, b[0], b[1], b[2], b[3], 0.0)                  # effort
        return clock, odom, imu, joints

    # ---- brake torque input ------------------------------------------------------------
    def _parse_brake(self, names: list[str],
                     effort: tuple[float, ...]) -> tuple[float, float, float, float] | None:
        """Brake torques in wheel order, or None (logged, counted) if the message is bad.

        Refused: a wheel name we do not know, a missing wheel, efforts not matching names,
        or a non-finite value. Negative torques are applied as zero (a brake cannot push)
        and logged.
        """
        if len(effort) == 4 and names == self._wheel_names \
                and math.isfinite(effort[0] + effort[1] + effort[2] + effort[3]):
            torques = effort                # the usual message: the wheels in order, finite
        else:
            reason = None
            if len(names) != len(effort):
                reason = f'{len(names)} names but {len(effort)} efforts'
            elif set(names) - set(itf.WHEELS):
                reason = f'unknown wheel name(s) {sorted(set(names) - set(itf.WHEELS))}'
            elif len(set(names)) != len(names):
                reason = 'a wheel named twice'
            elif len(set(names)) != len(itf.WHEELS):
                reason = f'missing wheel(s) {sorted(set(itf.WHEELS) - set(names))}'
            elif not all(math.isfinite(e) for e in effort):
                reason = 'non-finite effort'
            if reason is not None:
                return self._refuse_brake(reason)
            by_name = dict(zip(names, effort))
            torques = tuple(by_name[w] for w in itf.WHEELS)
        if min(torques) < 0.0:
            self.get_logger().warning('negative brake torque applied as zero',
                                      throttle_duration_sec=1.0)
        return torques  # type: ignore[return-value]

    def _refuse_brake(self, reason: str, kind: str = 'content') -> None:
        self.rejected += 1
        if self._log_due(kind):
            self.get_logger().warning(f'brake torque refused: {reason}; {self.rejected} so far')
        return None

    def _on_brake(self, data: bytes) -> None:
        try:
            stamp_pair, _, names, _, _, effort = wire.decode_joint_state(data)
        except wire.WireError as err:
            self._refuse_brake(f'malformed message ({err})')
            return
        torques = self._parse_brake(names, effort)
        if torques is None:
            return
        stamp = wire.stamp_ns(stamp_pair)
        sent = self._sent.pop(stamp, None)
        if sent is not None:
            self.latencies.append(time.monotonic() - sent)
        if self.mode == 'realtime':
            # newest wins, by stamp: an answer older than the one applied (stamps going
            # backwards) or to a state not published yet (a jump ahead) is refused
            if stamp < self._newest_stamp or self._awaiting is None or stamp > self._awaiting:
                self._refuse_brake(f'stamp {stamp * 1e-9:.3f} s is older than the one applied '
                                   'or newer than the last state', 'stamp')
                return
            self._newest = torques
            self._newest_stamp = stamp
            if stamp == self._awaiting and not self._ahead:
                # the torque of the next period is known now: integrate it while the loop
                # waits for the tick, which then only publishes
                self._apply_newest_torque()
                self._ahead = self._step()
                if self._ahead:     # and its messages: the tick then only sends them
                    self._prepared = (self.k, self.state_messages())
        else:
            if self._awaiting is None or stamp != self._awaiting:
                # an answer to another step (late, answered twice, or a foreign node)
                awaited = ('no state' if self._awaiting is None
                           else f'the state of {self._awaiting * 1e-9:.3f} s')
                self._refuse_brake(f'stamp {stamp * 1e-9:.3f} s does not answer the state '
                                   f'awaited ({awaited})', 'stamp')
                return
            self.sim.set_brake(torques)
            self._step_and_publish()
        if self.after_answer is not None:
            self.after_answer()

    # ---- stepping ----------------------------------------------------------------------
    @property
    def reached_duration(self) -> bool:
        """Whether simulation time has reached ``duration`` (> 0), to half an RK4 step."""
        return self.duration > 0.0 and self.sim.t >= self.duration - 0.5 * self.sim.config.dt

    def request_stop(self) -> None:
        """End at the next step (safe to call from a signal handler: only sets a flag)."""
        self._stop_requested = True

    def _step_and_publish(self) -> None:
        """Integrate one control period with the held torque, then publish (or finish)."""
        if self._step():
            self._publish_and_wait()

    def _step(self) -> bool:
        """Integrate one control period with the held torque; False once finished."""
        if self.done.done() or self.reached_duration or self._stop_requested:
            self._finish()
            return False
        try:
            self.sim.advance(self.steps_per_period)
        except FloatingPointError as err:
            self.get_logger().error(str(err))
            self._finish(ok=False)
            return False
        self.k += 1
        return True

    def _publish_and_wait(self) -> None:
        self._sent_wall = time.monotonic()         # the loop latency counts from here
        self.publish_state()
        self._awaiting = round(self.sim.t * 1e9)
        if len(self._sent) >= 64:                  # answers that never came: forget the oldest
            del self._sent[next(iter(self._sent))]
        self._sent[self._awaiting] = self._sent_wall

    def start(self) -> None:
        """Begin stepping (for ``autostart: false``); the start-up wait still applies."""
        self._go = True
        self._start_wall = time.monotonic()

    def peers_ready(self) -> bool:
        """The brake-torque publisher and the state subscribers are matched: as many on the
        joint states as on the odometry (every consumer of a state takes both; a recorder
        matched late lost the first joint state under load), one at least on the others."""
        return (self.sub_brake.get_publisher_count() > 0
                and self.pub_odom.get_subscription_count() >= self.expected_subscribers
                and self.pub_joints.get_subscription_count() >= self.expected_subscribers
                and all(p.get_subscription_count() > 0 for p in (self.pub_clock, self.pub_imu)))

    def _on_lockstep_watch(self) -> None:
        """Start once peers are matched; turn a missing answer into a counted miss."""
        now = time.monotonic()
        if not self._started:
            if not self._go:
                return
            if self.peers_ready() or now - self._start_wall > self.peer_wait:
                if not self.peers_ready():
                    self.get_logger().warning(
                        f'not all peers matched after {self.peer_wait} s (brake-torque publisher, '
                        f'{self.expected_subscribers} state subscriber(s)): starting anyway; zero '
                        'brake torque while no brake torque arrives')
                self._started = True
                self._publish_and_wait()
            return
        if self.done.done():
            return
        # Without any brake publisher there is nobody to wait for: step freely, a few control
        # periods per tick (fewer than the topics' queue depth, so that subscribers such as a
        # recorder keep up; see STREAM_QOS).
        free_running = self.sub_brake.get_publisher_count() == 0
        for _ in range(FREE_RUN_BURST if free_running else 0):
            if self.done.done():
                break
            self.sim.set_brake((0.0, 0.0, 0.0, 0.0))
            self._step_and_publish()
        if free_running or self.done.done():
            return
        if now - self._sent_wall > self.timeout:
            self.misses += 1
            self.get_logger().warning(
                f'no brake torque for t = {self.sim.t:.3f} s within {self.timeout} s: '
                f'zero torque applied (miss {self.misses})', throttle_duration_sec=1.0)
            self.sim.set_brake((0.0, 0.0, 0.0, 0.0))
            self._step_and_publish()

    def _on_realtime_tick(self) -> None:
        if self.done.done() or not self._go:
            return
        if not self._started:
            # as in lockstep: begin once the peers (and a recorder) hear us, or after peer_wait
            if not self.peers_ready() and time.monotonic() - self._start_wall <= self.peer_wait:
                return
            self._started = True
            self._next_due_ns = next_call_ns(self._timer)
            self._publish_and_wait()
            return
        due, lost = self._periods_due()
        if self._newest_stamp != self._awaiting:
            self.late_answers += 1
        done = 0                        # periods integrated for this tick
        if self._ahead:                 # the first one was integrated in advance
            self._ahead = False
            done = 1
        while done < due and not (self.reached_duration or self._stop_requested):
            self._apply_newest_torque()
            if not self._step():        # a non-finite state: the node has finished
                return
            done += 1
        if done == 0:                   # the end was published at an earlier tick
            self._finish()
            return
        self.skipped_ticks += done - 1 + lost
        self._publish_and_wait()

    def _periods_due(self) -> tuple[int, int]:
        """(periods to integrate now, periods lost) since the last tick.

        1 and 0 normally. rcl's timer drops the ticks that fell due while a tick was late (it
        sets its next call to the next period still ahead), so a late tick finds its next
        call more than one period beyond the previous one: the periods in between are
        integrated now, up to ``max_catch_up``, and the rest counted as lost (simulation
        time falls behind by them). Each callback follows one call of the timer, so at least
        one period is due (a reading of the two clocks split by preemption could say 0).
        """
        next_ns = next_call_ns(self._timer)
        due = periods_between(next_ns, self._next_due_ns, self._period_ns)
        self._next_due_ns = next_ns
        lost = due - 1 - self._max_catch_up
        if lost <= 0:
            return due, 0
        self.lost_periods += lost
        self.get_logger().warning(
            f'a tick came {(due - 1) * self._period_ns * 1e-9:.3f} s late at t = '
            f'{self.sim.t:.3f} s: {lost} periods beyond max_catch_up not integrated, '
            f'simulation time is {self.lost_periods * self._period_ns * 1e-9:.3f} s behind '
            'the wall clock', throttle_duration_sec=1.0)
        return due - lost, lost

    def _apply_newest_torque(self) -> None:
        """Hold the newest brake torque for the next period, or zero once it is too old."""
        now_ns = round(self.sim.t * 1e9)
        if self._newest_stamp >= 0 and now_ns - self._newest_stamp > self.brake_timeout_ns:
            if self._newest != (0.0, 0.0, 0.0, 0.0):
                self.get_logger().warning(
                    f'no brake torque newer than t = {self._newest_stamp * 1e-9:.3f} s at t = '
                    f'{self.sim.t:.3f} s: zero torque applied', throttle_duration_sec=1.0)
            self.stale_brakes += 1
            self._newest = (0.0, 0.0, 0.0, 0.0)
            self._brake_stale = True
        elif self._brake_stale and self._newest_stamp == now_ns:
            self._brake_stale = False
            self.get_logger().info(f'brake torque resumed at t = {self.sim.t:.3f} s')
        self.sim.set_brake(self._newest)

    def _finish(self, ok: bool = True) -> None:
        """End the run: ``done`` gets ``ok`` (False: the state became non-finite; the node's
        process then exits with status 1)."""
        if not self.done.done():
            self._timer.cancel()
            lat = sorted(self.latencies)
            timing = (f'; answer latency p50 {1e3 * lat[len(lat) // 2]:.3f} ms, '
                      f'p99 {1e3 * lat[int(0.99 * (len(lat) - 1))]:.3f} ms' if lat else '')
            realtime = (f'; {self.late_answers} late answers, {self.skipped_ticks} skipped '
                        f'ticks, {self.lost_periods} lost periods'
                        if self.mode == 'realtime' else '')
            self.get_logger().info(
                f'finished at t = {self.sim.t:.3f} s after {self.k} control periods '
                f'({self.misses} missed answers, {self.rejected} refused brake messages{timing}'
                f'{realtime})')
            self.done.set_result(ok)


def vehicle_name(node: Node) -> str:
    return str(node.get_parameter('vehicle.preset').value)


def main(args=None) -> int:
    return main_for(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
