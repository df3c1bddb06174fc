#!/usr/bin/env bash
# The demo: the largest real pieces that exist, end to end through the service. The DEM
# engine's verification report, then bedtwin-server on its embedded defaults (loopback, a free
# port), a DEM program (400 clumps settling) and a coupled program (a flexible sleeper with its
# pad on a bed), a ballast bed, a loading program and a flexible sleeper on it, the study's cases
# on it and on another packing of it,
# and a bench3 bed with F3-F5 on three flexible sleepers, submitted over JSON-RPC with live progress, their results read back through the
# protocol, a dashboard screenshot, and the server stopped cleanly.
set -euo pipefail
BIN="${1:-build/bin}"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"
BIN="$(cd "$BIN" && pwd)"
DATA="$ROOT/runs/demo-server"
echo "== BedTwin $("$BIN/bedtwin" --version | awk '{print $2}') demo =="
echo
echo "-- verification (analytic and published references): DEM, then flexible bodies --"
"$BIN/bedtwin" verify --filter dem/ | tail -n 1
"$BIN/bedtwin" verify --filter mfbd/ | tail -n 1
echo
echo "-- bedtwin-server (data in $DATA) --"
mkdir -p "$DATA"
rm -f "$DATA/server.json"
"$BIN/bedtwin-server" --data "$DATA" --listen 127.0.0.1:0 --http 127.0.0.1:0 --files-root "$ROOT" --import-root "$ROOT/examples/bench-logs" >"$DATA/server.log" 2>&1 &
SERVER_PID=$!
stop_server() {
  if kill -0 "$SERVER_PID" 2>/dev/null; then
    kill -TERM "$SERVER_PID"
    wait "$SERVER_PID" || true
  fi
}
trap stop_server EXIT
for _ in $(seq 1 300); do
  [ -f "$DATA/server.json" ] && break
  kill -0 "$SERVER_PID" 2>/dev/null || { cat "$DATA/server.log"; exit 1; }
  sleep 0.1
done
PORT="$(sed -E 's/.*"port":([0-9]+).*/\1/' "$DATA/server.json")"
HTTP_PORT="$(sed -E 's/.*"http_port":([0-9]+).*/\1/' "$DATA/server.json")"
export BEDTWIN_SERVER="127.0.0.1:$PORT"
grep -m2 -E "listening|auth:" "$DATA/server.log" | sed -E 's/^[^ ]+ [a-z]+ /  /'
echo "  dashboard: http://127.0.0.1:$HTTP_PORT/   metrics: http://127.0.0.1:$HTTP_PORT/metrics"
echo
echo "-- submit examples/programs/clump-settle.json (400 ballast-like clumps settling) --"
JOB_OUT="$("$BIN/bedtwin" submit examples/programs/clump-settle.json --watch)"
echo "$JOB_OUT"
JOB="$(echo "$JOB_OUT" | awk '/^job /{print $2; exit}')"
echo
echo "-- results of job $JOB over the protocol (kinetic energy, decimated to 8 points) --"
"$BIN/bedtwin" results "$JOB" --series kinetic_translational --max-points 8 | sed -n '/^kinetic_translational/,$p'
echo
echo
echo "-- submit examples/programs/sleeper-on-spheres.json (flexible sleeper + pad on a bed, coupled DEM-MFBD) --"
CJOB_OUT="$("$BIN/bedtwin" submit examples/programs/sleeper-on-spheres.json --watch)"
echo "$CJOB_OUT" | grep -E "^job |state|progress|final_settlement|mean_bed_reaction|mean_load|sleeper_mass|peak_acc|interface_work_mismatch|warning"
CJOB="$(echo "$CJOB_OUT" | awk '/^job /{print $2; exit}')"
echo
echo "-- sleeper settlement of job $CJOB over the protocol (positive down, decimated to 8 points) --"
"$BIN/bedtwin" results "$CJOB" --series sleeper_settlement --max-points 8 | sed -n '/^sleeper_settlement/,$p'
echo
LOG="${BEDTWIN_DEMO_LOG:-examples/bench-logs/usp-20mpa-run3}"
echo "-- a bench log, $LOG: imported, then diagnosed by the server --"
MEAS="$("$BIN/bedtwin" import "$ROOT/$LOG" --by-path --json | /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["measurement_id"])')"
echo "  measurement $MEAS"
echo "{\"type\": \"diagnosis\", \"measurement_id\": $MEAS}" > "$DATA/diagnose-$MEAS.json"
DJOB_OUT="$("$BIN/bedtwin" submit "$DATA/diagnose-$MEAS.json" --watch)"
DJOB="$(echo "$DJOB_OUT" | awk '/^job /{print $2; exit}')"
"$BIN/bedtwin" results "$DJOB" --json | /usr/bin/python3 -c '
import json, sys
s = json.load(sys.stdin)["summary"]
print("  verdict:", s["verdict"])
print("  " + s["summary"])
for c in s["causes"]:
    print("  cause %s (%s): %s" % (c["name"], c["title"], ", ".join("%s = %.4g" % (k, v) for k, v in c["parameters"].items() if isinstance(v, (int, float)))))
g = s["gain"]
print("  held-out NRMSE %.3f -> %.3f (%.0f %% lower)" % (g["heldout_nrmse_before"], g["heldout_nrmse_after"], 100 * g["reduction"]))
print("  report:", s["report"])'
echo "  report folder: $DATA/runs/$DJOB/report (report.md, plots/*.png); dashboard: http://127.0.0.1:$HTTP_PORT/?job=$DJOB"
echo
echo "-- a ballast bed built as a job (examples/programs/bed-small.json: the slice scaled to 10-20 mm stones), then a loading program on it --"
BJOB_OUT="$("$BIN/bedtwin" submit examples/programs/bed-small.json --watch)"
BJOB="$(echo "$BJOB_OUT" | awk '/^job /{print $2; exit}')"
"$BIN/bedtwin" results "$BJOB" --json | /usr/bin/python3 -c '
import json, sys
s = json.load(sys.stdin)["summary"]
print("  bed: %d stones, %d spheres; void ratio of the sphere model in the control volume %.3f -> %.3f after %g preload cycle(s); sleeper settlement %.2f mm" % (
    s["stones"], s["spheres"], s["before_compaction"]["void_ratio_spheres"], s["after_compaction"]["void_ratio_spheres"], s["preload_cycles"], s["sleeper_settlement_mm"]))'
echo "  section: $DATA/runs/$BJOB/section.png"
/usr/bin/python3 -c 'import json, sys; p = json.load(open(sys.argv[1])); p["bed_job"] = int(sys.argv[2]); json.dump(p, open(sys.argv[3], "w"))' \
  examples/programs/bed-run-small.json "$BJOB" "$DATA/bed-run-$BJOB.json"
RJOB_OUT="$("$BIN/bedtwin" submit "$DATA/bed-run-$BJOB.json" --watch)"
RJOB="$(echo "$RJOB_OUT" | awk '/^job /{print $2; exit}')"
"$BIN/bedtwin" results "$RJOB" --json | /usr/bin/python3 -c '
import json, sys
s = json.load(sys.stdin)["summary"]
print("  run on bed job %s (bed.json %s):" % (s["bed"]["job"], s["bed"]["bed_json_fnv1a"]))
for x in s["sleepers"]:
    print("    sleeper %d: settlement %.3f mm, contacts max %d mean %.1f, mean reaction %.3f kN" % (x["sleeper"], x["settlement_mm"], x["contacts_max"], x["contacts_mean"], x["mean_reaction_kN"]))
for x in s["points"]:
    print("    point %s (%.0f mm below sleeper %d): peak acceleration %.3g m/s2, max displacement %.3f mm" % (x["point"], x["depth_mm"], x["sleeper"], x["peak_acceleration_m_per_s2"], x["max_displacement_mm"]))'
echo "  plot: $DATA/runs/$RJOB/output/series.png"
echo
echo "-- the same bed with a flexible sleeper on the study's sprung pad (examples/programs/coupled-on-bed-small.json, coupled DEM-MFBD) --"
/usr/bin/python3 -c 'import json, sys; p = json.load(open(sys.argv[1])); p["scene"]["bed"]["bed_job"] = int(sys.argv[2]); json.dump(p, open(sys.argv[3], "w"))' \
  examples/programs/coupled-on-bed-small.json "$BJOB" "$DATA/coupled-on-bed-$BJOB.json"
FJOB_OUT="$("$BIN/bedtwin" submit "$DATA/coupled-on-bed-$BJOB.json" --watch)"
FJOB="$(echo "$FJOB_OUT" | awk '/^job /{print $2; exit}')"
"$BIN/bedtwin" results "$FJOB" --json | /usr/bin/python3 -c '
import json, sys
s = json.load(sys.stdin)["summary"]
print("  on bed job %s (bed.json %s): %d stones, a half sleeper of %d FE nodes (the model carries %g of the load)" % (
    sys.argv[1], s["saved_bed"]["bed_json_hash"], s["bodies"], s["fe_nodes"], s["load_share"]))
print("  sleeper settlement %.3f mm, peak acceleration %.3g m/s2, mean bed reaction %.2f N under a mean load of %.2f N + weight %.2f N" % (
    1e3 * s["final_settlement_m"], s["peak_acceleration_m_s2"], s["mean_bed_reaction_N"], s["mean_load_N"], 9.81 * s["sleeper_mass_kg"]))
print("  interface work DEM %.4g J, MFBD %.4g J; wall time DEM %.1f s, MFBD + coupling %.1f %%" % (
    s["interface_work_dem_J"], s["interface_work_fe_J"], s["wall_split"]["dem_s"], 100 * s["wall_split"]["mfbd_and_coupling_fraction"]))' "$BJOB"
echo "  ParaView: $DATA/runs/$FJOB/output/sleeper.pvd and particles.pvd"
echo
echo "-- the study's cases on that bed and on another packing of it as one job, shortened (a paper program: 20 and 25 MPa, without and with the pad, one cycle at 10 Hz, on both beds; docs/paper.md) --"
/usr/bin/python3 -c 'import json, sys; p = json.load(open(sys.argv[1])); p["bed"]["seed"] += 1; p["name"] += ", another packing"; json.dump(p, open(sys.argv[2], "w"))' \
  examples/programs/bed-small.json "$DATA/bed-small-packing2.json"
B2JOB_OUT="$("$BIN/bedtwin" submit "$DATA/bed-small-packing2.json" --watch)"
B2JOB="$(echo "$B2JOB_OUT" | awk '/^job /{print $2; exit}')"
/usr/bin/python3 -c 'import json, sys; json.dump({"type": "paper", "name": "the study'"'"'s cases on two packings of the demo bed, shortened", "bed_job": int(sys.argv[1]),
  "replica_bed_jobs": [int(sys.argv[2])], "pressures_MPa": [20, 25], "cycles": 1, "frequency_Hz": 10}, open(sys.argv[3], "w"))' "$BJOB" "$B2JOB" "$DATA/paper-$BJOB.json"
PJOB_OUT="$("$BIN/bedtwin" submit "$DATA/paper-$BJOB.json" --watch)"
PJOB="$(echo "$PJOB_OUT" | awk '/^job /{print $2; exit}')"
"$BIN/bedtwin" results "$PJOB" --json | /usr/bin/python3 -c '
import json, sys
s = json.load(sys.stdin)["summary"]
print("  load factor %.4g on bed job %s and its other packing, job %s; %d cases, each the mean of the two beds" % (s["load_scale"], s["bed"]["job"], sys.argv[1], len(s["cases"])))
for c in s["cases"]:
    per = " (per bed: %s)" % " / ".join("%.3f mm, %.1f" % (b["settlement_mm"], b["contacts_mean"]) for b in c.get("per_bed", []) if b["settlement_mm"] is not None)
    print("    %-12s " % c["name"] + ("FAILED: %s" % c["error"] if c["error"] else "settlement %.3f mm, contacts max %.1f mean %.1f" % (c["settlement_mm"], c["contacts_max"], c["contacts_mean"]) + per))
for f in s["findings"]:
    print("    %s: %s" % (f["finding"], "reproduced" if f["reproduced"] else "NOT reproduced"))' "$B2JOB"
echo "  report: $DATA/runs/$PJOB/report/report.md"
echo
echo "-- the three phased actuators: a small bench3 bed built as a job (examples/programs/bed-bench3-small.json), then F3-F5 on three flexible sleepers under rails (examples/programs/coupled-three-sleepers-on-bench3-small.json) --"
B3_OUT="$("$BIN/bedtwin" submit examples/programs/bed-bench3-small.json --watch)"
B3JOB="$(echo "$B3_OUT" | awk '/^job /{print $2; exit}')"
/usr/bin/python3 -c 'import json, sys; p = json.load(open(sys.argv[1])); p["scene"]["bed"]["bed_job"] = int(sys.argv[2]); json.dump(p, open(sys.argv[3], "w"))' \
  examples/programs/coupled-three-sleepers-on-bench3-small.json "$B3JOB" "$DATA/three-sleepers-$B3JOB.json"
TJOB_OUT="$("$BIN/bedtwin" submit "$DATA/three-sleepers-$B3JOB.json" --watch)"
TJOB="$(echo "$TJOB_OUT" | awk '/^job /{print $2; exit}')"
"$BIN/bedtwin" results "$TJOB" --json | /usr/bin/python3 -c '
import json, sys
s = json.load(sys.stdin)["summary"]
print("  on bed job %s: %d stones; three sleepers of %d FE nodes each, stepped together" % (sys.argv[1], s["bodies"], s["fe_nodes"]))
for x in s["sleepers"]:
    print("    sleeper %d (%s%s): settlement %.3f mm, peak acceleration %.3g m/s2, mean bed reaction %.1f N under a mean load of %.1f N%s, contacts mean %.1f, exchange error %.1f %%" % (
        x["sleeper"], x["actuator"] or "no actuator", ", main" if x["main"] else "", 1e3 * x["final_settlement_m"], x["peak_acceleration_m_s2"],
        x["mean_bed_reaction_N"], x["mean_load_N"], " and %.1f N from the rails" % x["mean_rail_seat_force_N"] if "mean_rail_seat_force_N" in x else "",
        x["contacts"]["mean"], 100 * x["interface_exchange_error"]))
if s.get("rails"):
    r = s["rails"]
    print("  rails: %d over sleepers %s, %.2f m, %d elements, %.2f kg, on pads of %.3g N/m" % (
        r["rails"], [x["sleeper"] for x in r["seats_on"]], r["length_m"], r["elements"], r["mass_kg"], r["pad"]["stiffness_N_per_m"]))
print("  wall time DEM %.1f s, MFBD + coupling %.1f %%" % (s["wall_split"]["dem_s"], 100 * s["wall_split"]["mfbd_and_coupling_fraction"]))' "$B3JOB"
echo "  ParaView: $DATA/runs/$TJOB/output/sleeper.pvd, sleeper3.pvd, sleeper5.pvd and particles.pvd"
echo
"$BIN/bedtwin" jobs | tail -n 10
RUN_DIR="$DATA/runs/$JOB"
if command -v chromium >/dev/null; then
  chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --window-size=1400,900 \
    --virtual-time-budget=6000 --screenshot="$DATA/dashboard.png" "http://127.0.0.1:$HTTP_PORT/?job=$CJOB" \
    >/dev/null 2>&1 && echo "Dashboard screenshot (job $CJOB): $DATA/dashboard.png"
  chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --window-size=1400,900 \
    --virtual-time-budget=6000 --screenshot="$DATA/diagnosis.png" "http://127.0.0.1:$HTTP_PORT/?job=$DJOB" \
    >/dev/null 2>&1 && echo "Dashboard screenshot (diagnosis, job $DJOB): $DATA/diagnosis.png"
  chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --window-size=1400,1400 \
    --virtual-time-budget=6000 --screenshot="$DATA/paper.png" "http://127.0.0.1:$HTTP_PORT/?job=$PJOB" \
    >/dev/null 2>&1 && echo "Dashboard screenshot (the study's cases, job $PJOB): $DATA/paper.png"
  chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --window-size=1400,1400 \
    --virtual-time-budget=6000 --screenshot="$DATA/three-sleepers.png" "http://127.0.0.1:$HTTP_PORT/?job=$TJOB" \
    >/dev/null 2>&1 && echo "Dashboard screenshot (three sleepers under rails, job $TJOB): $DATA/three-sleepers.png"
fi
echo
echo "Open in ParaView: $RUN_DIR/output/particles.pvd (particles), $RUN_DIR/output/contacts.pvd"
echo "(force network), $RUN_DIR/results.xmf (final state from results.h5). Arrays: $RUN_DIR/results.h5."
echo "Coupled run: $DATA/runs/$CJOB/output/sleeper.pvd (deformed sleeper and pad) with particles.pvd."
echo "Bed: $DATA/runs/$BJOB/bed.vtu (stones' spheres, Glyph by radius) with sleeper1.vtu."
echo "The server stays reachable while it runs at $BEDTWIN_SERVER; stopping it now (SIGTERM)."
