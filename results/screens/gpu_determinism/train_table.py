"""The table gpu_level0.sh and gpu_train_level0.sh print last: for every training folder under ROOT (default
/tmp/tr), a hash of its policy file and its summary's steady env-steps/s and wall time.

    python3 results/screens/gpu_determinism/train_table.py [ROOT]
"""

import hashlib
import json
import pathlib
import sys

root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "/tmp/tr")
print("| training | policy hash | env-steps/s | wall s |\n|---|---|---|---|")
for d in sorted(p for p in root.iterdir() if p.is_dir()):
    try:
        s = json.loads((d / "summary.json").read_text())
        h = hashlib.sha1((d / "policy.msgpack").read_bytes()).hexdigest()[:12]
    except (OSError, ValueError) as e:
        print(f"| {d.name} | failed: {type(e).__name__} | | |")
        continue
    print(f"| {d.name} | {h} | {s.get('env_steps_per_s', 0):,.0f} | {s.get('wall_s', 0):.0f} |")
