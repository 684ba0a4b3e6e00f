"""How soon a fresh participant finds the live nodes (``ros2 param get --no-daemon`` does this
in every call: a new node, a short spin, then the lookup), under a Fast DDS profile.

    python bench/discovery.py                      # the project's profile (tools/env.sh)
    python bench/discovery.py --profile my.xml --lookups 12

Starts ``bringup`` (factor 1, no recorder), then ``--lookups`` times a fresh process that
creates a node and polls ``get_node_names()`` until ``drillstring_sim`` is there; prints each
time to discovery and how many found it within 0.5 s and 2 s.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

LOOKUP = """
import sys, time, rclpy
rclpy.init()
t0 = time.monotonic()
node = rclpy.create_node("discovery_probe_%d" % int(sys.argv[1]))
while time.monotonic() - t0 < 5.0:
    if "drillstring_sim" in node.get_node_names():
        print(f"{time.monotonic() - t0:.3f}")
        break
    time.sleep(0.01)
else:
    print("nan")
node.destroy_node()
rclpy.shutdown()
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", help="Fast DDS profile for every process (default: the caller's)")
    ap.add_argument("--lookups", type=int, default=12)
    args = ap.parse_args()
    env = dict(os.environ)
    if args.profile:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = env["FASTDDS_DEFAULT_PROFILES_FILE"] = args.profile
    nodes = subprocess.Popen([sys.executable, "-m", "drillstring_analysis.ros.bringup", "--ros-args", "-p", "record:=false",
                              "-p", "advice:=false"], cwd=REPO, env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(15.0)        # numba and the nodes up
        times = []
        for i in range(args.lookups):
            out = subprocess.run([sys.executable, "-c", LOOKUP, str(i)], env=env, capture_output=True, text=True,
                                 timeout=30).stdout.strip()
            times.append(float(out.splitlines()[-1]) if out else float("nan"))
        print(f"profile {env.get('FASTDDS_DEFAULT_PROFILES_FILE', '(Fast DDS defaults)')}")
        print("time to find drillstring_sim [s]: " + ", ".join(f"{t:.2f}" for t in times))
        print(f"found within 0.5 s: {sum(t <= 0.5 for t in times)} of {len(times)}; "
              f"within 2 s: {sum(t <= 2.0 for t in times)} of {len(times)}")
    finally:
        nodes.send_signal(2)
        nodes.wait(10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
