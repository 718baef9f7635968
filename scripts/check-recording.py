#!/usr/bin/env python3
"""Check a collector-hil recording folder with third-party readers.

- bus.log parses with python-can's can.LogReader (the candump -L format) and
  cantools decodes every plant frame in it with the DBC;
- ticks.mf4 opens with asammdf and holds the same samples as ticks.csv;
- PlantContact (one-sided contact), decoded with the DBC, says what ticks.csv says of
  each brush in the same tick: on or off the rail, and the gap to the signal's 0.001 mm.

Prints one JSON object (counts per message, channels, samples); exits non-zero
on the first problem. Needs `pip install python-can cantools asammdf`.

    python3 scripts/check-recording.py out/rec --dbc hil-config/collector-hil.dbc
"""

import argparse
import csv
import json
import math
import os
import sys

import can
import cantools


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", help="recording folder")
    ap.add_argument("--dbc", default="hil-config/collector-hil.dbc")
    ap.add_argument("--no-mdf", action="store_true", help="skip the ticks.mf4 check")
    args = ap.parse_args()

    db = cantools.database.load_file(args.dbc)
    plant = {m.frame_id: m for m in db.messages if m.senders and "Plant" in m.senders[0]}
    if not plant:
        plant = {m.frame_id: m for m in db.messages if m.name.startswith("Plant")}
    counts = {}
    decoded = 0
    lines = 0
    contact = []
    for msg in can.LogReader(os.path.join(args.dir, "bus.log")):
        lines += 1
        m = plant.get(msg.arbitration_id)
        if m is None:
            counts.setdefault(hex(msg.arbitration_id), 0)
            counts[hex(msg.arbitration_id)] += 1
            continue
        # Raises on a frame that does not fit the DBC (length, ranges are not checked).
        values = m.decode(msg.data, decode_choices=False)
        if m.name == "PlantContact":
            contact.append(values)
        decoded += 1
        counts[m.name] = counts.get(m.name, 0) + 1
    out = {"bus_log_frames": lines, "plant_frames_decoded": decoded, "by_message": counts}

    with open(os.path.join(args.dir, "ticks.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    out["ticks_csv_rows"] = len(rows)
    if contact:
        # One PlantContact a tick, in tick order (the plant sends it every tick).
        if len(contact) != len(rows):
            raise SystemExit(f"bus.log: {len(contact)} PlantContact frames, ticks.csv {len(rows)} rows")
        off = 0
        for k, (c, r) in enumerate(zip(contact, rows)):
            for brush in ("upper", "lower"):
                lost = r[f"contact_lost_{brush}"] == "true"
                on = c[f"Contact{brush.title()}"] == 1
                if on == lost:
                    raise SystemExit(f"tick {r['tick']}: PlantContact.Contact{brush.title()} = {int(on)}, "
                                     f"ticks.csv contact_lost_{brush} = {r[f'contact_lost_{brush}']}")
                gap_mm = float(r[f"brush_{brush}_gap_m"]) * 1000.0
                if abs(c[f"Gap{brush.title()}"] - min(gap_mm, 65.535)) > 0.0005 + 1e-9:
                    raise SystemExit(f"tick {r['tick']}: PlantContact.Gap{brush.title()} = "
                                     f"{c[f'Gap{brush.title()}']} mm, ticks.csv {gap_mm} mm")
                off += lost
        out["contact_ticks_checked"] = len(contact)
        out["brush_ticks_off"] = off
    if not args.no_mdf:
        from asammdf import MDF

        mdf = MDF(os.path.join(args.dir, "ticks.mf4"))
        names = sorted(set(mdf.channels_db) - {"time"})
        out["mdf_channels"] = len(names)
        for col in ("collector_disp_m", "brush_upper_n", "speed_m_per_s"):
            sig = mdf.get(col)
            if len(sig.samples) != len(rows):
                raise SystemExit(f"ticks.mf4 {col}: {len(sig.samples)} samples, ticks.csv {len(rows)} rows")
            for k, (a, r) in enumerate(zip(sig.samples, rows)):
                b = float(r[col])
                if not (a == b or (math.isnan(a) and math.isnan(b))):
                    raise SystemExit(f"ticks.mf4 {col}[{k}] = {a}, ticks.csv {b}")
            t = sig.timestamps
            if len(t) and abs(t[-1] - float(rows[-1]["time_s"])) > 1e-12:
                raise SystemExit(f"ticks.mf4 time {t[-1]}, ticks.csv {rows[-1]['time_s']}")
        out["mdf_samples"] = len(mdf.get("collector_disp_m").samples)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
