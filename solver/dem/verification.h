#pragma once
#include <string>
#include <vector>

#include "solver/verify/report.h"

namespace bedtwin::dem {
// DEM verification cases: Hertz impacts, restitution, oblique impact, incline, rolling
// friction, clump mass properties, rigid-body rotation, energy conservation and balance.
std::vector<verify::Case> verification_cases();

// The rebound curves of the Chung & Ooi (2011) sweeps (cases dem/chung_ooi_4 … 8), per test and
// material: the contact point's slip after the impact over the separation speed, v_t'/v_n',
// against the slip before it over the approach speed, v_t/v_n, as Maw, Barber & Fawcett (1976)
// plot them, signed so that the slip before is positive. The reference (the contact law solved in continuous time) at `points` values across
// each sweep, the DEM at the sweep's own values (with the reference there too).
struct ImpactCurve {
  std::string test, what, material;
  std::vector<double> reference_x, reference_y;
  std::vector<double> dem_x, dem_y, reference_at_dem_y;
};
std::vector<ImpactCurve> chung_ooi_curves(int points = 60);
}  // namespace bedtwin::dem
