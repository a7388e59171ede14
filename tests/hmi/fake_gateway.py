"""A scripted RCP gateway for the HMI's browser tests, beside the real simulator.

It speaks the gateway's lines (greeting, ids, QUEUED/STARTED/COMPLETED, the strategy dialogue, KO for unknown
commands) and makes the link delay felt: `SET uplink_delay` / `SET downlink_delay` hold every later reply back by
their sum. Head motions are real: MOVE HEAD publishes a head trajectory to the simulator, whose camera then turns,
so the detection box the page draws comes from the simulator's own renderer and detections. It starts by turning
the head away from the antenna. Walking, GOTO, GRAB and DROP are answered only (the planners are not part of this
test). Usage: fake_gateway.py PORT.
"""

import asyncio
import re
import sys

import rclpy
from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

HEAD_SPEED_RAD_S = 1.5
HEAD_LIMITS = {"head_pan": (-1.047, 1.047), "head_tilt": (-0.785, 0.261)}


class Robot:
    def __init__(self):
        rclpy.init()
        self.node = rclpy.create_node("fake_gateway")
        self.pub = self.node.create_publisher(JointTrajectory, "/joint_trajectory", 10)
        self.pan = 0.0
        self.tilt = 0.0
        self.next_id = 1
        self.delay_s = {"uplink_delay": 0.0, "downlink_delay": 0.0}

    def head_to(self, pan, tilt):
        pan = min(max(pan, HEAD_LIMITS["head_pan"][0]), HEAD_LIMITS["head_pan"][1])
        tilt = min(max(tilt, HEAD_LIMITS["head_tilt"][0]), HEAD_LIMITS["head_tilt"][1])
        duration = max(abs(pan - self.pan), abs(tilt - self.tilt)) / HEAD_SPEED_RAD_S + 0.1
        self.pan, self.tilt = pan, tilt
        msg = JointTrajectory()
        msg.joint_names = ["head_pan", "head_tilt"]
        point = JointTrajectoryPoint()
        point.positions = [pan, tilt]
        point.time_from_start = Duration(sec=int(duration), nanosec=int((duration % 1) * 1e9))
        msg.points = [point]
        self.pub.publish(msg)
        return duration


async def session(robot, reader, writer):
    queue = asyncio.Queue()

    async def emit(line, after_s=0.0):
        # Every reply crosses the link: the delay in force when it is sent, both ways.
        delay = robot.delay_s["uplink_delay"] + robot.delay_s["downlink_delay"]
        await asyncio.sleep(after_s + delay)
        await queue.put(line)

    async def pump():
        while True:
            line = await queue.get()
            writer.write((line + "\n").encode())
            await writer.drain()

    pump_task = asyncio.create_task(pump())
    writer.write(b"OK RCP 1.0 rcp_gateway ready, session 1; CONNECT <profile> [<secret>], profiles observer, operator\n")
    await writer.drain()
    waiting_grab = {}
    try:
        while True:
            raw = await reader.readline()
            if not raw:
                return
            text = raw.decode(errors="replace").strip()
            cid = robot.next_id
            robot.next_id += 1
            up = text.upper()
            if up.startswith("CONNECT"):
                words = text.split()
                if len(words) >= 3 and words[2] == "hoap3":
                    asyncio.create_task(emit(f"OK COMMAND {cid} COMPLETED SESSION 1 PROFILE {words[1]} CONTROL"))
                else:
                    asyncio.create_task(emit(f"KO COMMAND {cid} BAD_SECRET profile needs its secret"))
            elif up in ("CONTROL BEGIN", "CONTROL END", "DISCONNECT", "DIRECT STOP", "STOP"):
                asyncio.create_task(emit(f"OK COMMAND {cid} COMPLETED"))
            elif m := re.match(r"SET (UPLINK_DELAY|DOWNLINK_DELAY) ([0-9.]+)$", up):
                asyncio.create_task(emit(f"OK COMMAND {cid} COMPLETED PARAM {m[1].lower()} {m[2]}"))
                robot.delay_s[m[1].lower()] = float(m[2])
            elif m := re.match(r"MOVE HEAD (UP|DOWN|LEFT|RIGHT) ([0-9.]+) DEGREES$", up):
                step = float(m[2]) * 3.14159265 / 180
                pan, tilt = robot.pan, robot.tilt
                pan += {"LEFT": step, "RIGHT": -step}.get(m[1], 0.0)
                tilt += {"DOWN": step, "UP": -step}.get(m[1], 0.0)
                duration = robot.head_to(pan, tilt)
                asyncio.create_task(emit(f"OK COMMAND {cid} QUEUED"))
                asyncio.create_task(emit(f"OK COMMAND {cid} STARTED", 0.05))
                asyncio.create_task(emit(f"OK COMMAND {cid} COMPLETED", duration))
            elif re.match(r"(MOVE (WALKING|TURNING)|GOTO|DROP) ", up):
                asyncio.create_task(emit(f"OK COMMAND {cid} QUEUED"))
                asyncio.create_task(emit(f"OK COMMAND {cid} STARTED", 0.1))
                asyncio.create_task(emit(f"NOTIFY PROGRESS {cid} 0.50 half way", 0.4))
                asyncio.create_task(emit(f"OK COMMAND {cid} COMPLETED", 0.8))
            elif up.startswith("GRAB "):
                waiting_grab[cid] = text
                asyncio.create_task(emit(f"OK COMMAND {cid} QUEUED"))
                asyncio.create_task(emit(f"SELECT STRATEGY FOR {cid} [right_arm, left_arm]", 0.1))
            elif m := re.match(r"USE STRATEGY FOR (\d+) (\S+)$", text, re.IGNORECASE):
                grab = int(m[1])
                if grab not in waiting_grab:
                    asyncio.create_task(emit(f"KO COMMAND {cid} NOT_WAITING command {grab} is not waiting for a strategy"))
                else:
                    del waiting_grab[grab]
                    asyncio.create_task(emit(f"OK COMMAND {cid} COMPLETED"))
                    asyncio.create_task(emit(f"OK COMMAND {grab} STARTED", 0.05))
                    asyncio.create_task(emit(f"OK COMMAND {grab} COMPLETED", 0.8))
            elif up == "QUERY POSITION":
                asyncio.create_task(emit(f"OK COMMAND {cid} COMPLETED POSITION 1.000 0.000 0.900"))
            else:
                asyncio.create_task(emit(f"KO COMMAND {cid} UNKNOWN_COMMAND {text.split()[0] if text else '(empty)'} is no command"))
    finally:
        pump_task.cancel()
        writer.close()


async def main():
    robot = Robot()
    port = int(sys.argv[1])
    server = await asyncio.start_server(lambda r, w: session(robot, r, w), "127.0.0.1", port, reuse_address=True)

    async def spin():
        # Publish the first head motion once the simulator has discovered us, then keep the node alive.
        for _ in range(40):
            if robot.pub.get_subscription_count() > 0:
                break
            await asyncio.sleep(0.1)
        robot.head_to(-1.0, 0.0)
        while True:
            rclpy.spin_once(robot.node, timeout_sec=0)
            await asyncio.sleep(0.05)

    asyncio.create_task(spin())
    print(f"fake gateway on {port}", flush=True)
    async with server:
        await server.serve_forever()


if __name__ == "__main__":
    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        pass
