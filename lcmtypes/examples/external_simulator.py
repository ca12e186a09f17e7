#!/usr/bin/env python3
"""A minimal external driving simulator for hscd, on the official LCM module.

What a lab's own simulator (Unity, CARLA, SCANeR, in-house) does to replace hsc-drive, in one
file (lcmtypes/README.md, "Driving simulator integration", is the contract):

- subscribes HSC_WHEEL_STATE (the wheel angle every tick) and HSC_EVENT (trial start and end);
- steps its vehicle from the wheel angle: here a kinematic bicycle on a straight two-lane road;
- publishes, at 100 Hz, HSC_ROAD_TORQUE (the road's feel on the wheel: here a speed-scaled
  centring torque) with tick = -1 (apply on arrival: real time) and HSC_VEHICLE_STATE;
- publishes, every Ts, both intents: HSC_AUTOMATION_INTENT (its lane-keeping plan) and
  HSC_HUMAN_INTENT (the participant's pre-designed path: here a lane change at 150 m), each a
  preview of Np + 1 steering-wheel angles, at the controller's sample times.

hscd must take the road torque from the bus: `[road] source = "bus"` in its config.

Generate the message types first (official lcm-gen, any 1.5.x):

    lcm-gen -p --ppath /tmp/hsc-py lcmtypes/hsc/*.lcm
    python3 lcmtypes/examples/external_simulator.py --types /tmp/hsc-py --duration 20

It runs in real time and prints one line per second (vehicle position, lane offset, road
torque). A lockstep rehearsal (`hscd --clock manual --lockstep`) needs the block protocol of
the README; hsc-drive implements it (tools/drive/src/link.rs).
"""

import argparse
import math
import sys
import time

DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"
TS_S = 0.1          # the controller period (hscd [controller] ts_s)
NP = 20             # the horizon (hscd [controller] np): Np + 1 preview samples
TICK_S = 0.001      # hscd's loop period
LANE_WIDTH_M = 3.5
SPEED_M_S = 15.0
WHEELBASE_M = 2.7
STEERING_RATIO = 15.0
LOOK_AHEAD_S = 1.0
CENTRING_NM_PER_RAD = 0.4   # road feel at the rig's scale, faded in with speed


def import_types(types_dir):
    if types_dir:
        sys.path.insert(0, types_dir)
    try:
        from hsc import (automation_intent_t, event_t, human_intent_t, road_torque_t,
                         vehicle_state_t, wheel_state_t)
    except ImportError as e:
        sys.exit(f"cannot import the hsc message types ({e}); generate them with "
                 "lcm-gen -p --ppath DIR lcmtypes/hsc/*.lcm and pass --types DIR")
    return automation_intent_t, event_t, human_intent_t, road_torque_t, vehicle_state_t, wheel_state_t


class Vehicle:
    """Kinematic bicycle on a straight road along +x; y is the lateral position (left +)."""

    def __init__(self):
        self.reset()

    def reset(self):
        self.x, self.y, self.heading = 0.0, -LANE_WIDTH_M / 2.0, 0.0

    def step(self, wheel_angle_rad, dt):
        delta = wheel_angle_rad / STEERING_RATIO
        self.x += dt * SPEED_M_S * math.cos(self.heading)
        self.y += dt * SPEED_M_S * math.sin(self.heading)
        self.heading += dt * SPEED_M_S * math.tan(delta) / WHEELBASE_M


def lateral_target(path, s):
    """Lateral position of a path at arc length s: 'keep' the right lane, or 'change' to the
    left lane over 150..210 m (a smooth cosine)."""
    right = -LANE_WIDTH_M / 2.0
    if path == "keep" or s < 150.0:
        return right
    if s > 210.0:
        return right + LANE_WIDTH_M
    return right + LANE_WIDTH_M * 0.5 * (1.0 - math.cos(math.pi * (s - 150.0) / 60.0))


def plan(vehicle, path):
    """Np + 1 steering-wheel angles, one per Ts, by rolling a copy of the vehicle forward
    under a pure-pursuit law toward the path (what hsc-drive's planner does, simplified)."""
    v = Vehicle()
    v.x, v.y, v.heading = vehicle.x, vehicle.y, vehicle.heading
    out = []
    d = SPEED_M_S * LOOK_AHEAD_S
    for _ in range(NP + 1):
        target = lateral_target(path, v.x + d)
        alpha = math.atan2(target - v.y, d) - v.heading
        wheel = STEERING_RATIO * math.atan(2.0 * WHEELBASE_M * math.sin(alpha) / d)
        out.append(wheel)
        for _ in range(10):
            v.step(wheel, TS_S / 10)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--types", help="folder with the lcm-gen Python output (else PYTHONPATH)")
    ap.add_argument("--url", default=None, help=f"LCM URL (default LCM_DEFAULT_URL or {DEFAULT_URL})")
    ap.add_argument("--duration", type=float, default=30.0, help="seconds to run")
    args = ap.parse_args()
    (automation_intent_t, event_t, human_intent_t, road_torque_t, vehicle_state_t,
     wheel_state_t) = import_types(args.types)
    import os
    import lcm

    lc = lcm.LCM(args.url or os.environ.get("LCM_DEFAULT_URL", DEFAULT_URL))
    vehicle = Vehicle()
    state = {"last_tick": None, "trial": -1, "t0": 0, "seq": int(time.time() * 1e6),
             "wheel": 0.0, "rate": 0.0, "sent": 0}

    def next_seq():
        state["seq"] += 1
        return state["seq"]

    def on_event(channel, data):
        ev = event_t.decode(data)
        if ev.kind == event_t.KIND_TRIAL_START:
            vehicle.reset()
            state["trial"], state["t0"] = ev.trial_id, ev.tick
        elif ev.kind == event_t.KIND_TRIAL_END:
            state["trial"] = -1

    def on_wheel(channel, data):
        ws = wheel_state_t.decode(data)
        last = state["last_tick"]
        if last is not None and ws.tick <= last:
            return
        steps = 1 if last is None else min(ws.tick - last, 1000)
        for _ in range(steps):
            vehicle.step(ws.angle_rad, TICK_S)
        state["last_tick"], state["wheel"], state["rate"] = ws.tick, ws.angle_rad, ws.rate_rad_s
        since = ws.tick + 1 - (state["t0"] if state["trial"] >= 0 else 0)
        if since % 10 == 0:   # 100 Hz: road torque and vehicle state
            speed_weight = min(1.0, SPEED_M_S / 3.0)
            rt = road_torque_t()
            rt.utime, rt.seq, rt.tick, rt.valid_ticks = ws.utime, next_seq(), -1, 1
            rt.wheel_tick, rt.trial_id = ws.tick, state["trial"]
            rt.torque_nm = -speed_weight * CENTRING_NM_PER_RAD * ws.angle_rad
            rt.source = "external_simulator.py"
            lc.publish("HSC_ROAD_TORQUE", rt.encode())
            vs = vehicle_state_t()
            vs.utime, vs.seq, vs.wheel_tick = ws.utime, next_seq(), ws.tick
            vs.x_m, vs.y_m, vs.heading_rad, vs.speed_m_s = vehicle.x, vehicle.y, vehicle.heading, SPEED_M_S
            vs.yaw_rate_rad_s = SPEED_M_S * math.tan(ws.angle_rad / STEERING_RATIO) / WHEELBASE_M
            vs.road_wheel_angle_rad = ws.angle_rad / STEERING_RATIO
            vs.s_m = vehicle.x
            vs.lane = 0 if vehicle.y < 0 else 1
            vs.lane_offset_m = vehicle.y - (-LANE_WIDTH_M / 2.0 if vs.lane == 0 else LANE_WIDTH_M / 2.0)
            vs.human_path_offset_m = vehicle.y - lateral_target("change", vehicle.x)
            vs.automation_path_offset_m = vehicle.y - lateral_target("keep", vehicle.x)
            vs.road_torque_nm = rt.torque_nm
            vs.obstacle_clearance_m = 1e9
            vs.trial_id = state["trial"]
            vs.source = "external_simulator.py"
            lc.publish("HSC_VEHICLE_STATE", vs.encode())
            state["sent"] += 1
        if since % int(round(TS_S / TICK_S)) == 0:   # every Ts: both intents
            sample = since // int(round(TS_S / TICK_S)) if state["trial"] >= 0 else -1
            for msg_type, channel, path in ((human_intent_t, "HSC_HUMAN_INTENT", "change"),
                                            (automation_intent_t, "HSC_AUTOMATION_INTENT", "keep")):
                m = msg_type()
                m.utime, m.seq = ws.utime, next_seq()
                m.preview_start_utime = ws.utime + int(TICK_S * 1e6)
                m.preview_start_sample, m.ts_s = sample, TS_S
                m.preview_angle_rad = plan(vehicle, path)
                m.n = len(m.preview_angle_rad)
                if msg_type is human_intent_t:
                    m.k_h_nm_per_rad, m.b_h_nms_per_rad = 1.0, 0.01
                m.source = "external_simulator.py"
                lc.publish(channel, m.encode())

    lc.subscribe("HSC_EVENT", on_event)
    lc.subscribe("HSC_WHEEL_STATE", on_wheel)
    end = time.time() + args.duration
    next_print = time.time() + 1.0
    while time.time() < end:
        lc.handle_timeout(20)
        if time.time() >= next_print:
            next_print += 1.0
            print(f"x {vehicle.x:8.1f} m  y {vehicle.y:+6.2f} m  wheel {state['wheel']:+.3f} rad  "
                  f"sent {state['sent']}", flush=True)
    print(f"done: {state['sent']} vehicle states", flush=True)


if __name__ == "__main__":
    main()
