#!/usr/bin/env bash
# Three flexible sleepers on the suite's mini bench3 bed, stopped twice and resumed: the same
# series as the uninterrupted run, byte for byte (couple_resume.sh does the stops), and the same
# figures of every sleeper in the summary (peaks, contacts, sums and works carried by the resume
# state, not by the series). With a fifth argument "rails", rails run over the three (the state of
# the rails is resumed too) and the summary's rails must agree as well.
set -euo pipefail
BIN="$1" SCENE="$2" BEDS="$3" OUT="$4" RAILS="${5:-}"
mkdir -p "$OUT"
/usr/bin/python3 -c "
import json
d = json.load(open('$SCENE'))
d['bed'] = {'saved': '$BEDS/mini-bench3', 'sleepers': [2, 1, 3]}; d['sleeper']['pad']['model'] = 'springs'
d['load']['A0'] = 120.0; d['coupling']['steps'] = 2000
if '$RAILS' == 'rails':
    d['rails'] = {'section': {'youngs_modulus': 2e11, 'inertia': 3e-9, 'mass_per_m': 1.0}, 'pad': {'stiffness': 1e6, 'damping': 500.0}}
    d['load'] = {'plate_half_length': d['load']['plate_half_length']}; del d['coupling']['steps']
    d['loading'] = {'stages': [{'type': 'cyclic', 'amplitude_kN': 0.12, 'frequency_Hz': 20, 'cycles': 1, 'actuators': ['F4']}]}
json.dump(d, open('$OUT/scene.json', 'w'))"
bash "$(dirname "$0")/couple_resume.sh" "$BIN" "$OUT/scene.json" "$OUT/runs" | tee "$OUT/resume.log"
grep -q "the same series" "$OUT/resume.log" || exit 1
/usr/bin/python3 - "$OUT/runs" <<'PY'
import json, sys
runs = sys.argv[1]
ref, run = (json.load(open(f'{runs}/{d}/summary.json')) for d in ('ref', 'run'))
same = ref['sleepers'] == run['sleepers'] and len(ref['sleepers']) == 3 and ref['rails'] == run['rails']
ref, run = ref['sleepers'], run['sleepers']
print(f"{'ok  ' if same else 'FAIL'} the summary's sleepers {'equal' if same else 'differ'} ({len(ref)} sleepers)")
if not same:
    print(json.dumps(ref, indent=1)); print(json.dumps(run, indent=1))
print("three sleepers resumed: the same series and summary" if same else "three sleepers resumed: the summaries differ")
sys.exit(0 if same else 1)
PY
