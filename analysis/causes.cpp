#include "analysis/causes.h"

#include <algorithm>
#include <map>

namespace bedtwin::analysis {

const std::vector<Cause>& cause_library() {
  static const std::vector<Cause> lib = [] {
    std::vector<Cause> v;
    v.push_back({"subgrade", "compliant subgrade under the ballast",
                 "larger cyclic sleeper and ballast displacement (all three sleepers alike), lower and more damped "
                 "track resonance in the acceleration spectrum; forces unchanged",
                 // [literature] clay E 20–60 MPa, sub-ballast 80–150 MPa; Zhai: 77.5 MN/m & 31.15 kN·s/m per rail seat.
                 {{"stiffness", "MN/m", 20.0, 2000.0, 40.0, 400.0, true}, {"damping", "kN*s/m", 5.0, 1000.0, 30.0, 300.0, true}},
                 {}, false,
                 [](Extensions& e, const std::vector<double>& x, const std::string&) {
                   e.subgrade = true, e.subgrade_k = x[0] * 1e6, e.subgrade_c = x[1] * 1e3;
                 }});
    v.push_back({"breakage", "ballast breakage and abrasion",
                 "settlement that keeps growing linearly with load cycles after the densification stage, most under "
                 "the most loaded sleeper; cyclic displacement and accelerations unchanged",
                 {{"rate", "um/cycle", 0.05, 300.0, 3.0, 60.0, true}}, {}, false,
                 [](Extensions& e, const std::vector<double>& x, const std::string&) { e.breakage = true, e.breakage_rate = x[0] * 1e-6; }});
    v.push_back({"usp_viscoelastic", "viscoelastic under-sleeper pad",
                 "smaller cyclic sleeper displacement (the pad is stiffer at the loading frequency than its static "
                 "stiffness) with a phase lag of displacement behind force; more damped resonance",
                 // [literature] PU pads: dynamic/static stiffness 1.2–2, loss factor 0.1–0.25.
                 {{"dynamic_ratio", "", 1.02, 4.0, 1.3, 2.0, false}, {"loss_factor", "", 0.01, 0.6, 0.1, 0.25, false}},
                 {}, false,
                 [](Extensions& e, const std::vector<double>& x, const std::string&) {
                   e.usp_viscoelastic = true, e.usp_dynamic_ratio = x[0], e.usp_loss_factor = x[1];
                 },
                 [](const ModelParameters& p) { return p.usp; }});
    v.push_back({"actuator_dynamics", "hydraulic actuator lag",
                 "measured forces lag the program and their cyclic part is attenuated while their mean is not; every "
                 "response lags with them",
                 // Servo-hydraulic actuators at full load: bandwidth 3–15 Hz, τ = 1/(2π f_c) ≈ 10–50 ms.
                 // Shorter lags at 2 Hz differ from a clock offset by less than the noise.
                 {{"lag", "ms", 0.2, 200.0, 10.0, 50.0, true}}, {}, false,
                 [](Extensions& e, const std::vector<double>& x, const std::string&) { e.actuator = true, e.actuator_tau = x[0] * 1e-3; }});
    v.push_back({"accelerometer_mount", "accelerometer mounting resonance",
                 "a resonance peak in the acceleration spectrum that no other channel shows; displacements and forces "
                 "unchanged",
                 {{"frequency", "Hz", 60.0, 700.0, 150.0, 450.0, true}, {"damping_ratio", "", 0.01, 0.5, 0.03, 0.15, true}},
                 {}, true,
                 [](Extensions& e, const std::vector<double>& x, const std::string&) {
                   e.mount = true, e.mount_f = x[0], e.mount_zeta = x[1];
                 }});
    v.push_back({"transducer_drift", "displacement transducer drift",
                 "one displacement channel departs linearly in time, from the start of the log and during rest too, "
                 "while its neighbours and the load do not",
                 {{"rate", "um/s", -200.0, 200.0, 4.0, 40.0, false, true}}, {"set_s3", "set_s4", "set_s5", "disp_b4"}, true,
                 [](Extensions& e, const std::vector<double>& x, const std::string& ch) {
                   e.drift = true, e.drift_channel = ch, e.drift_rate = x[0] * 1e-6;
                 }});
    v.push_back({"hanging_sleeper", "initial gap under a sleeper",
                 "one sleeper travels further each cycle (it closes the gap before it bears), with impact bursts in the "
                 "acceleration; its neighbours carry more",
                 {{"gap", "mm", 0.02, 6.0, 0.3, 2.5, true}}, {"3", "4", "5"}, false,
                 [](Extensions& e, const std::vector<double>& x, const std::string& s) {
                   e.hanging = true, e.hanging_sleeper = std::stoi(s), e.hanging_gap = x[0] * 1e-3;
                 }});
    v.push_back({"load_calibration", "pressure-to-force calibration gain",
                 "forces, cyclic displacements and the acceleration scale by one factor while the oil pressure "
                 "matches the program; settlement scales by the factor to the power of the bed's load exponent",
                 // The load exponent of the settlement law is fitted with the gain: one load level does not
                 // fix it, and a bed's own differs from the study's 2.5 [derived] (the coupled DEM bed of
                 // examples/bench-logs/coupled-run-b: 0.89× the settlement for 0.85× the load, n ≈ 0.7).
                 {{"gain", "", 0.5, 2.0, 1.08, 1.25, false, true}, {"load_exponent", "", 0.3, 5.0, 1.2, 3.0, false}}, {}, false,
                 [](Extensions& e, const std::vector<double>& x, const std::string&) {
                   e.calibration = true, e.calibration_gain = x[0], e.calibration_load_exponent = x[1];
                 }});
    return v;
  }();
  return lib;
}

const Cause* find_cause(const std::string& name) {
  for (const auto& c : cause_library())
    if (c.name == name) return &c;
  return nullptr;
}

std::string separating_measurement(const std::string& a, const std::string& b) {
  const std::string x = std::min(a, b), y = std::max(a, b);
  static const std::map<std::pair<std::string, std::string>, std::string> table = {
      {{"subgrade", "usp_viscoelastic"}, "a displacement transducer on the ballast surface under the sleeper (disp_b4): a soft subgrade moves the ballast, a stiff pad does not"},
      {{"actuator_dynamics", "load_calibration"}, "load cells on the actuators (F3–F5) at a second loading frequency: a lag grows with frequency, a calibration gain does not"},
      {{"breakage", "transducer_drift"}, "a rest period without load: drift goes on, breakage stops"},
      {{"hanging_sleeper", "subgrade"}, "settlement transducers on all three loaded sleepers: a gap moves one, a subgrade all"},
      {{"load_calibration", "subgrade"}, "the actuator load cells (F3–F5): a calibration gain shows in the force, a subgrade does not"},
      {{"breakage", "load_calibration"}, "the actuator load cells (F3–F5)"},
  };
  auto it = table.find({x, y});
  if (it != table.end()) return it->second;
  return "a channel on which the two extensions differ: repeat the run at a second load level and frequency";
}

}  // namespace bedtwin::analysis
