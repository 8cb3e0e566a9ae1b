"""Benchmark of the recorder (issue 31): the overhead camera at 30 frames/s beside the teaching topics.

A publisher process sends ``overhead_camera/image_raw`` (640×480 rgb8, 921 600 bytes, sensor-data QoS:
best effort) and ``overhead_camera/camera_info`` at 30 Hz, ``epuck/pose`` at 30 Hz, ``odom`` at 20 Hz,
``cmd_vel`` at 10 Hz, ``irldc/state`` at 1 Hz and an ``irldc/experience`` record every 2 s (the teaching
topics at the sim's rates), for ``--seconds`` s; the built ``recorder --camera`` records them to MCAP on
this machine's disk (its defaults: flush to the OS each second, fsync each second). Measured:

- dropped messages per topic: sent − stored (the bag's ``metadata.yaml``, checked against the MCAP
  summary that Foxglove's reader reads); beside it a second process that only counts what it receives
  (a raw subscription with the recorder's QoS: best effort, keep last 100 for the camera), so a
  message DDS lost on the way (best effort: not resent) is told apart from one the recorder lost
  (received by the counter, not stored);
- headroom: the recorder's CPU time over the run (``/proc/PID/stat``) as a share of one core, and its
  reciprocal (how many times the load it could take on that core); its peak resident memory.

    nice -n 10 ./project run python benchmarks/bench_record_camera.py [--seconds 60] [--out /tmp/bench_rec] \
        [--fastdds-profile src/irldc_ros/config/fastdds_large_data.xml]

Target: no message dropped in 60 s; state the headroom.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
RATES = {"overhead_camera/image_raw": 30, "overhead_camera/camera_info": 30, "epuck/pose": 30, "odom": 20,
         "cmd_vel": 10, "irldc/state": 1, "irldc/experience": 0.5}


def cpu_seconds(pid):
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def peak_rss_mib(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def messages():
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import CameraInfo, Image
    from std_msgs.msg import Int32
    from irldc_ros import messages as m
    image = Image(height=480, width=640, encoding="rgb8", step=640 * 3)
    image.data = bytes(640 * 480 * 3)
    return {"overhead_camera/image_raw": lambda i: image, "overhead_camera/camera_info": lambda i: CameraInfo(),
            "epuck/pose": lambda i: PoseStamped(), "odom": lambda i: Odometry(), "cmd_vel": lambda i: Twist(),
            "irldc/state": lambda i: Int32(data=i),
            "irldc/experience": lambda i: m.pack_experience(m.Experience(i, i, 0, i + 1, 0, 0))}


def count(out):
    """The counting subscriber (``--count-only``): every topic of :data:`RATES` with the recorder's request,
    until ``<out>.stop`` exists; writes {topic: received} as YAML to ``out``."""
    import rclpy
    from irldc_ros import bag_qos, bagio
    rclpy.init()
    node = rclpy.create_node("bench_record_counter")
    got = dict.fromkeys(RATES, 0)
    subs = []
    for name in RATES:
        spec = bagio.CONTRACT[name]
        contract = spec.qos if not isinstance(spec.qos, int) else None
        request = bag_qos.adapt_request_to_offers([contract] if contract else [], contract)
        def on(raw, name=name):
            got[name] += 1
        subs.append(node.create_subscription(bagio.message_class(spec.msgtype), name, on, request, raw=True))
    stop = Path(f"{out}.stop")
    while not stop.exists():
        rclpy.spin_once(node, timeout_sec=0.1)
    Path(out).write_text(yaml.safe_dump(got))
    node.destroy_node()
    rclpy.shutdown()


def publish(seconds):
    """Publish at the rates for ``seconds`` s once the recorder and the counter subscribe all; {topic: sent}."""
    import rclpy
    from irldc_ros import bagio
    from irldc_ros_base import topics
    rclpy.init()
    node = rclpy.create_node("bench_record_publisher")
    by_name = {t.name: t for t in topics.ALL}
    make = messages()
    pubs = {}
    for name in RATES:
        spec = bagio.CONTRACT[name]
        pubs[name] = (topics.publisher(node, by_name[name]) if name in by_name else
                      node.create_publisher(type(make[name](0)), name, spec.qos))
    deadline = time.monotonic() + 60
    while not all(p.get_subscription_count() >= 2 for p in pubs.values()):      # the recorder and the counter
        if time.monotonic() > deadline:
            sys.exit("bench_record_camera: the recorder never subscribed")
        time.sleep(0.05)
    time.sleep(1.0)                     # the recorder's side of the matches (a volatile sample is lost else)
    sent = dict.fromkeys(RATES, 0)
    t0 = time.monotonic()
    tick = 1 / 30
    step = 0
    while time.monotonic() - t0 < seconds:
        now = time.monotonic() - t0
        for name, rate in RATES.items():
            if now * rate >= sent[name]:
                pubs[name].publish(make[name](sent[name]))
                sent[name] += 1
        step += 1
        time.sleep(max(0.0, t0 + step * tick - time.monotonic()))
    time.sleep(2.0)                     # what is in flight arrives
    node.destroy_node()
    rclpy.shutdown()
    return sent


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--out", type=Path, default=Path("/tmp/bench_record_camera"))
    p.add_argument("--keep", action="store_true", help="keep the bag (1.7 GB for 60 s)")
    p.add_argument("--fastdds-profile", type=Path, metavar="XML",
                   help="FASTRTPS_DEFAULT_PROFILES_FILE for all three processes, e.g. "
                        "src/irldc_ros/config/fastdds_large_data.xml (default: Fast DDS' own defaults)")
    p.add_argument("--count-only", metavar="FILE", help=argparse.SUPPRESS)       # the counting subscriber
    args = p.parse_args(argv)
    if args.fastdds_profile:
        os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(args.fastdds_profile.resolve())
    if args.count_only:
        return count(args.count_only)
    shutil.rmtree(args.out, ignore_errors=True)
    args.out.mkdir(parents=True)
    bag = args.out / "bag"
    exe = ROOT / "install" / "irldc_ros" / "lib" / "irldc_ros" / "recorder"
    log = open(args.out / "recorder.log", "w")
    rec = subprocess.Popen([str(exe), "-o", str(bag), "--camera"], stdout=log, stderr=subprocess.STDOUT)
    counted = args.out / "counted.yaml"
    counter = subprocess.Popen([sys.executable, __file__, "--count-only", str(counted)])
    try:
        time.sleep(1.0)
        cpu0, t0 = cpu_seconds(rec.pid), time.monotonic()
        sent = publish(args.seconds)
        cpu, wall = cpu_seconds(rec.pid) - cpu0, time.monotonic() - t0
        rss = peak_rss_mib(rec.pid)
    finally:
        rec.send_signal(signal.SIGINT)
        Path(f"{counted}.stop").touch()
        rec.wait(timeout=60)
        log.close()
        counter.wait(timeout=60)
    received = yaml.safe_load(counted.read_text())
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    stored = {t["topic_metadata"]["name"].lstrip("/"): t["message_count"] for t in info["topics_with_message_count"]}
    from mcap.reader import make_reader
    with open(bag / info["relative_file_paths"][0], "rb") as f:
        summary = make_reader(f).get_summary()
    in_file = {c.topic.lstrip("/"): summary.statistics.channel_message_counts.get(cid, 0)
               for cid, c in summary.channels.items()}
    size = sum(f.stat().st_size for f in bag.iterdir())
    print(f"Fast DDS profile: {args.fastdds_profile or 'none (its defaults)'}; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"recorded {args.seconds:g} s to {bag} ({size / 1e6:.0f} MB, {info['custom_data']['recording']}), "
          f"recorder exit {rec.returncode}")
    print(f"{'topic':30s} {'rate':>5s} {'sent':>6s} {'stored':>6s} {'dropped':>7s} {'counter got':>11s} "
          f"{'lost in DDS':>11s} {'by recorder':>11s}")
    dropped = by_recorder = 0
    for name, rate in RATES.items():
        assert in_file.get(name, 0) == stored.get(name, 0), f"{name}: metadata.yaml and the MCAP summary differ"
        lost = sent[name] - stored.get(name, 0)
        dropped += max(lost, 0)
        mine = max(0, received[name] - stored.get(name, 0))
        by_recorder += mine
        print(f"{name:30s} {rate:5g} {sent[name]:6d} {stored.get(name, 0):6d} {lost:7d} {received[name]:11d} "
              f"{sent[name] - received[name]:11d} {mine:11d}")
    share = cpu / wall
    print(f"dropped {dropped} of {sum(sent.values())} messages (the counter lost "
          f"{sum(sent.values()) - sum(received.values())}; stored fewer than the counter got: {by_recorder}); "
          f"recorder CPU {cpu:.1f} s in {wall:.1f} s = "
          f"{100 * share:.0f} % of one core (headroom ×{1 / share:.1f}); peak RSS {rss:.0f} MiB; "
          f"{size / 1e6 / args.seconds:.1f} MB/s to disk")
    if not args.keep:
        shutil.rmtree(bag, ignore_errors=True)
    return 1 if dropped or rec.returncode else 0


if __name__ == "__main__":
    sys.exit(main())
