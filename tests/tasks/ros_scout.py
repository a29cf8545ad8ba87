"""A simulated Super Scout as a ROS 1 node, for tests/tasks/test_ros_bridge.py.

The embedded simulator publishes one ``sensor_msgs/Range`` per sonar, waits for the
``geometry_msgs/Twist`` that answers them, turns it back into wheel speeds and steps the
robot: lockstep, so the path is the same whatever the machine's load. After ``--steps``
steps it stops publishing and records, for ``--linger`` seconds, every twist that still
arrives (the bridge's stop on silence, and on exit). Writes JSON to ``--out``: the poses, the
ranges published, the twists answering them and the twists after the steps with their times.

    python ros_scout.py --world corridor-turns --steps 500 --linger 3 --out scout.json
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import time

from senmp.tasks.navigation import Simulator, load_world
from senmp.tasks.navigation.controller import wheels_of
from senmp.tasks.navigation.robot import RobotSpec, sonar_angles
from senmp.tasks.navigation.ros1 import import_ros

TOPIC = "/scout/sonar{}"
CMD_VEL = "/scout/cmd_vel"


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--world", default="corridor-turns")
    parser.add_argument("--steps", type=int, required=True)
    parser.add_argument("--linger", type=float, default=0.0)
    parser.add_argument("--wait", type=float, default=60.0, help="for the bridge to connect")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    rospy, sensor_msgs, geometry_msgs = import_ros()
    robot = RobotSpec()
    sim = Simulator(load_world(args.world), robot)
    angles = sonar_angles(robot.sonarcount)
    rospy.init_node("simulated_scout", disable_signals=True)
    twists: queue.Queue = queue.Queue()
    rospy.Subscriber(CMD_VEL, geometry_msgs.Twist,
                     lambda m: twists.put((time.monotonic(), m.linear.x, m.angular.z)))
    pubs = [rospy.Publisher(TOPIC.format(i), sensor_msgs.Range, queue_size=100)
            for i in range(robot.sonarcount)]
    deadline = time.monotonic() + args.wait
    while any(p.get_num_connections() == 0 for p in pubs):
        if time.monotonic() > deadline:
            print("ros_scout: the bridge did not subscribe", file=sys.stderr)
            return 3
        time.sleep(0.05)
    time.sleep(0.5)  # the bridge's publisher reaches our subscriber
    poses, published, answers = [sim.pose.tolist()], [], []
    began = time.monotonic()
    for step in range(args.steps):
        while not twists.empty():  # nothing sent before these readings answers them
            twists.get_nowait()
        ranges = [float(d) for d in sim.distances]
        published.append(ranges)
        for i, pub in enumerate(pubs):
            msg = sensor_msgs.Range()
            msg.header.seq = step
            msg.header.frame_id = f"sonar{i}"
            msg.radiation_type = sensor_msgs.Range.ULTRASOUND
            msg.field_of_view = 2 * 0.21816615649929116
            msg.min_range = 0.0
            msg.max_range = robot.saturation_range
            msg.range = ranges[i]
            pub.publish(msg)
        try:
            _, linear, angular = twists.get(timeout=20.0)
        except queue.Empty:
            print(f"ros_scout: no twist answered step {step}", file=sys.stderr)
            return 4
        answers.append([linear, angular])
        sim.step(*wheels_of(linear, angular))
        poses.append(sim.pose.tolist())
    silent = time.monotonic()
    seconds = silent - began
    print("silent", flush=True)  # the test may now stop the bridge
    after = []
    while time.monotonic() < silent + args.linger:
        try:
            t, linear, angular = twists.get(timeout=0.05)
        except queue.Empty:
            continue
        after.append([t - silent, linear, angular])
    with open(args.out, "w") as fh:
        json.dump({"poses": poses, "published": published, "answers": answers,
                   "after": after, "seconds": seconds, "angles": angles.tolist(),
                   "onsets": sim.onsets}, fh)
    rospy.signal_shutdown("done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
