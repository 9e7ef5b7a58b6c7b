"""The recorder at saturation (issue 7, target 5): messages a second with every queue full.

Two figures, because the recording has two stages on two cores (vsc_bringup.recorder,
vsc_bringup.bag.writer_process):

* ``intake``: the recorder's own work in the loop's process: take a message from DDS, read
  its stamp, frame it for the writer. The nine per-step topics of the stack, as the bytes
  the nodes publish (vsc_plant.wire), are published in bursts of ``burst`` messages per
  topic into the recorder's queues (1000 deep, so nothing is overwritten), and one
  ``Recorder.poll()`` that takes them all is timed. Best of ``repeats`` bursts; every burst
  must arrive whole.
* ``writer``: the bag writer child alone: ``BagWriterProcess`` given ``messages`` of the same
  bytes as fast as it takes them, timed until ``close()`` returns (the MCAP file written,
  its summary and metadata.yaml included).

A 1 kHz loop needs 9,000 messages a second (plus /diagnostics at 1 Hz).

    .venv/bin/python bench/recorder_saturation.py
"""
from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

from vsc_plant import interface as itf
from vsc_plant import wire


def step_messages() -> dict[str, bytes]:
    """One message of each per-step topic, serialized as the nodes do (stamp 1 s)."""
    base = itf.BASE_FRAME
    joints = list(itf.PLANT_JOINTS)
    encoders = {
        itf.CLOCK: (wire.clock_encoder(), 0),
        itf.ODOM: (wire.odometry_encoder(itf.ODOM_FRAME, base), 13),
        itf.IMU: (wire.imu_encoder(base), 10),
        itf.JOINT_STATES: (wire.joint_state_encoder(base, joints), 3 * len(joints)),
        itf.WRENCH: (wire.wrench_encoder(base), 6),
        itf.REFERENCE: (wire.twist_encoder(base), 6),
        itf.ESTIMATE: (wire.vector3_encoder(base), 3),
        itf.BRAKE_TORQUE: (wire.joint_state_encoder(base, itf.WHEELS, position=False,
                                                    velocity=False), len(itf.WHEELS)),
        itf.ALLOCATOR_MOMENT: (wire.vector3_encoder(base), 3),
    }
    return {topic: enc.encode(1, 0, *[0.5] * n) for topic, (enc, n) in encoders.items()}


def intake(domain_id: int, burst: int = 900, repeats: int = 5) -> float:
    """Messages a second that ``Recorder.poll`` takes and hands to the writer (best burst)."""
    import rclpy
    from rclpy.task import Future

    from vsc_bringup.recorder import DEFAULT_TOPICS, Recorder, message_class
    from vsc_plant.ros_common import STREAM_QOS, make_executor

    messages = step_messages()
    tmp = Path(tempfile.mkdtemp(prefix='vsc_rec_sat_'))
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        recorder = Recorder({t: DEFAULT_TOPICS[t] for t in messages}, bag_dir=tmp / 'bag',
                            context=context, writer='process', poll_period_s=3600.0)
        feeder = rclpy.create_node('saturation_feeder', context=context)
        pubs = {t: feeder.create_publisher(message_class(DEFAULT_TOPICS[t]), t, STREAM_QOS)
                for t in messages}
        ex = make_executor(context)
        ex.add_node(recorder)
        ex.add_node(feeder)
        deadline = time.monotonic() + 20.0
        while not all(p.get_subscription_count() for p in pubs.values()):
            if time.monotonic() > deadline:
                raise RuntimeError('the recorder did not match the feeder within 20 s')
            ex.spin_until_future_complete(Future(), timeout_sec=0.02)
        best = 0.0
        expected = burst * len(messages)
        for _ in range(repeats):
            for topic, pub in pubs.items():
                data = messages[topic]
                for _ in range(burst):
                    pub.publish(data)
            time.sleep(0.05)                 # (delivery in one process is synchronous)
            t0 = time.perf_counter()
            taken = recorder.poll()
            elapsed = time.perf_counter() - t0
            if taken != expected:
                raise RuntimeError(f'a burst of {expected} messages arrived as {taken}')
            best = max(best, taken / elapsed)
        recorder.destroy_node()
        feeder.destroy_node()
        return best
    finally:
        rclpy.try_shutdown(context=context)
        shutil.rmtree(tmp, ignore_errors=True)


def writer(messages: int = 100_000) -> float:
    """Messages a second that the bag writer child writes, until its bag is closed."""
    from vsc_bringup.bag.writer_process import BagWriterProcess
    from vsc_bringup.recorder import DEFAULT_TOPICS
    from vsc_plant.ros_common import STREAM_QOS

    samples = step_messages()
    topics = list(samples)
    tmp = Path(tempfile.mkdtemp(prefix='vsc_writer_sat_'))
    try:
        bag = BagWriterProcess(tmp / 'bag')
        for topic in topics:
            bag.add_topic(topic, DEFAULT_TOPICS[topic], STREAM_QOS)
        t0 = time.perf_counter()
        for i in range(messages):
            topic = topics[i % len(topics)]
            bag.write(topic, samples[topic], (i // len(topics)) * 1_000_000)
        bag.close()
        return messages / (time.perf_counter() - t0)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> int:
    import os
    from vsc_bringup.dds import local_environment
    local_environment(os.environ)
    from vsc_bringup.domains import own_domain_id
    domain = own_domain_id()      # ROS_DOMAIN_ID, else a domain claimed for this run
    print(f'recorder intake at saturation: {intake(domain):,.0f} messages/s')
    print(f'bag writer child at saturation: {writer():,.0f} messages/s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
