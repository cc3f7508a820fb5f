"""Reads a ULog file with pyulog (PyPI, pinned) and prints what it holds as one JSON object:
topics and their sample counts, the parameters, the info strings, the logged messages, and the
first sample of vehicle_attitude.q. Exits 1 when pyulog cannot read the file."""

import json
import sys

from pyulog import ULog

try:
    u = ULog(sys.argv[1])
except Exception as e:  # pylint: disable=broad-except
    print(f"pyulog cannot read {sys.argv[1]}: {e}")
    sys.exit(1)

out = {
    "topics": sorted({d.name for d in u.data_list}),
    "samples": {d.name: len(d.data["timestamp"]) for d in u.data_list},
    "params": {k: float(v) for k, v in u.initial_parameters.items()},
    "changed": [[int(t), k, float(v)] for t, k, v in u.changed_parameters],
    "info": {k: v for k, v in u.msg_info_dict.items() if isinstance(v, str)},
    "messages": [[int(m.log_level), m.message] for m in u.logged_messages],
    "dropouts": len(u.dropouts),
}
att = [d for d in u.data_list if d.name == "vehicle_attitude"]
if att:
    out["first_q"] = [float(att[0].data[f"q[{i}]"][0]) for i in range(4)]
    out["last_t"] = int(att[0].data["timestamp"][-1])
print(json.dumps(out))
