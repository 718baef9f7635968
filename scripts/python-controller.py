#!/usr/bin/env python3
"""A controller under test written against the DBC alone: python-can + cantools.

Skyhook damping on the collector, DamperForce = -c * CollectorVel, one DamperCommand
per PlantMotion frame, the Counter advancing by one. It knows nothing of
collector-hil but hil-config/collector-hil.dbc (or a DBC from `collector-hil dbc
--config FILE` when the ids are moved). Needs `pip install python-can cantools`.

    python3 scripts/python-controller.py --channel vcan0
"""

import argparse
import sys

import can
import cantools


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--channel", default="vcan0", help="SocketCAN interface")
    ap.add_argument("--dbc", default="hil-config/collector-hil.dbc", help="the CAN contract")
    ap.add_argument("--damping", type=float, default=2000.0, help="skyhook coefficient, N*s/m")
    ap.add_argument("--max-force", type=float, default=2000.0, help="force limit, N")
    ap.add_argument("--count", type=int, default=0, help="stop after this many commands (0: never)")
    args = ap.parse_args()

    db = cantools.database.load_file(args.dbc)
    motion = db.get_message_by_name("PlantMotion")
    command = db.get_message_by_name("DamperCommand")
    # Only PlantMotion reaches this socket: the kernel filters, Python decodes less.
    bus = can.Bus(
        channel=args.channel,
        interface="socketcan",
        can_filters=[{"can_id": motion.frame_id, "can_mask": 0x7FF, "extended": False}],
    )
    # One line on stdout once the socket is open: a test (or a person) knows frames will be seen.
    print(f"python controller: listening on {args.channel}", flush=True)
    counter = 0
    sent = 0
    try:
        for msg in bus:
            vel = motion.decode(msg.data)["CollectorVel"] / 1000.0  # mm/s -> m/s
            force = max(-args.max_force, min(args.max_force, -args.damping * vel))
            data = command.encode(
                {"Mode": "Force", "Counter": counter, "DamperCoeff": 0, "DamperForce": force}
            )
            bus.send(can.Message(arbitration_id=command.frame_id, data=data, is_extended_id=False))
            counter = (counter + 1) % 256
            sent += 1
            if args.count and sent >= args.count:
                break
    except KeyboardInterrupt:
        pass
    finally:
        bus.shutdown()
    print(f"python controller: {sent} DamperCommand frames sent on {args.channel}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
