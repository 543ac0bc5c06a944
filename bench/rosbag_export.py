"""What rosbag2 export and import cost.

* export_share: CPU time of ``tracksim export rosbag`` on a run directory (``tracksim.execution.bags.export_run_dir``:
  reading the CSVs, rebuilding course and terrain, writing one MCAP bag per run) over the CPU time of the MuJoCo run
  that made it (``tracksim.execution.runner.run_scenario``, one controller, one run of the shipped ``sand-curved``,
  capped at ``--sim-s`` simulated seconds, default 100). Both in this process, ``time.process_time``; the run
  directory is then exported again from the results in memory (what ``tracksim run --rosbag`` does):
  ``export_in_memory_share``.
* metrics_s: wall and CPU time of ``tracksim metrics BAG --pose-topic /odom --path-topic /plan --json ...`` (a
  subprocess, imports included) on a synthetic log of ``--hours`` hours (default 1) of 50 Hz
  ``nav_msgs/Odometry`` along a straight ``nav_msgs/Path``, written here with rosbags (not timed).

Usage: ``python bench/rosbag_export.py [--json FILE] [--sim-s S] [--hours H]``. The machine is shared: read the
ratios, not the absolute times.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def export_share(sim_s: float, tmp: Path) -> dict[str, float]:
    from tracksim.execution.bags import export_run_dir
    from tracksim.execution.runner import clear_caches, run_scenario
    from tracksim.scenario import SCENARIOS_DIR, load_scenario

    scenario = load_scenario(SCENARIOS_DIR / "sand-curved.toml")
    clear_caches()
    start = time.process_time()
    results = run_scenario(scenario, tmp / "run", "off", controllers=["hbz"], runs=1, progress=False,
                           max_time_s=sim_s, plots=False)
    run_cpu = time.process_time() - start
    clear_caches()  # the export rebuilds the terrain, as `tracksim export rosbag` in a new process would
    start = time.process_time()
    export_run_dir(tmp / "run", out_dir=tmp / "bags")
    export_cpu = time.process_time() - start
    clear_caches()
    start = time.process_time()
    export_run_dir(tmp / "run", out_dir=tmp / "bags-memory", scenario=scenario, results=results)
    memory_cpu = time.process_time() - start
    bag = next((tmp / "bags").iterdir())
    return {"simulated_s": float(results[0].trajectory["time_s"][-1]), "run_cpu_s": round(run_cpu, 3),
            "export_cpu_s": round(export_cpu, 3), "export_share": round(export_cpu / run_cpu, 4),
            "export_in_memory_cpu_s": round(memory_cpu, 3), "export_in_memory_share": round(memory_cpu / run_cpu, 4),
            "bag_bytes": sum(f.stat().st_size for f in bag.iterdir())}


def synthetic_log(path: Path, hours: float, rate_hz: float = 50.0, speed_mps: float = 1.0) -> int:
    """A bag of ``hours`` of Odometry at ``rate_hz`` weaving ±0.3 m around a straight /plan; returns messages."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    t = store.types
    n = int(round(hours * 3600 * rate_hz))
    times = np.arange(n) / rate_hz
    x = speed_mps * times
    y = 0.3 * np.sin(2 * math.pi * x / 25.0)
    yaw = np.arctan(0.3 * 2 * math.pi / 25.0 * np.cos(2 * math.pi * x / 25.0))

    def header(time_s: float) -> object:
        ns = int(round(time_s * 1e9))
        return t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                        frame_id="odom")

    def pose(px: float, py: float, pyaw: float) -> object:
        return t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=px, y=py, z=0.0),
                                           orientation=t["geometry_msgs/msg/Quaternion"](
                                               x=0.0, y=0.0, z=math.sin(pyaw / 2), w=math.cos(pyaw / 2)))

    zero = t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    twist = t["geometry_msgs/msg/TwistWithCovariance"](twist=t["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
                                                       covariance=np.zeros(36))
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        plan = writer.add_connection("/plan", "nav_msgs/msg/Path", typestore=store)
        ends = [t["geometry_msgs/msg/PoseStamped"](header=header(0.0), pose=pose(px, 0.0, 0.0))
                for px in (-5.0, x[-1] + 5.0)]
        writer.write(plan, 0, store.serialize_cdr(t["nav_msgs/msg/Path"](header=header(0.0), poses=ends),
                                                  "nav_msgs/msg/Path"))
        odom = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store)
        for i in range(n):
            message = t["nav_msgs/msg/Odometry"](
                header=header(times[i]), child_frame_id="base_link",
                pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose(x[i], y[i], yaw[i]), covariance=np.zeros(36)),
                twist=twist)
            writer.write(odom, int(round(times[i] * 1e9)), store.serialize_cdr(message, "nav_msgs/msg/Odometry"))
    return n


def metrics_time(hours: float, tmp: Path) -> dict[str, float]:
    bag = tmp / "hour"
    messages = synthetic_log(bag, hours)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    tracksim = Path(sys.executable).with_name("tracksim")
    proc = subprocess.run([str(tracksim), "metrics", str(bag), "--pose-topic", "/odom", "--path-topic", "/plan",
                           "--json", str(tmp / "hour.json")], capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"tracksim metrics failed: {proc.stderr.strip()}")
    metrics = json.loads((tmp / "hour.json").read_text())
    return {"hours": hours, "messages": messages, "metrics_wall_s": round(wall, 3),
            "metrics_cpu_s": round((after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime), 3),
            "samples": metrics["samples"], "cross_track_rms_m": metrics["cross_track_rms_m"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the figures here")
    parser.add_argument("--sim-s", type=float, default=100.0, help="simulated seconds of the MuJoCo run")
    parser.add_argument("--hours", type=float, default=1.0, help="hours of the synthetic log")
    args = parser.parse_args()
    os.environ.setdefault("MUJOCO_GL", "disable")
    with tempfile.TemporaryDirectory() as tmp:
        figures = {"export": export_share(args.sim_s, Path(tmp)), "metrics": metrics_time(args.hours, Path(tmp))}
    text = json.dumps(figures, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")


if __name__ == "__main__":
    main()
