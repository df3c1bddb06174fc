#pragma once
// Deposition: stones rained in layers, each layer placed just above what has settled, so that
// no stone falls further than a layer (a single tall rain drops stones up to a metre onto each
// other, which at a reduced modulus overlaps small spheres beyond the engine's guard).
#include "solver/dem/generate.h"
#include "solver/dem/system.h"

namespace bedtwin::bed {

struct RainOptions {
  Eigen::Vector2d lo = Eigen::Vector2d::Zero(), hi = Eigen::Vector2d::Ones();  // footprint (x, y), m
  double floor = 0.0;         // lowest z of the first layer, m
  double layer_height = 0.12; // m
  double gap = 0.005;         // between the highest settled sphere and the next layer, m
  double settle_s = 0.15;     // run after each layer, s
  double fill_fraction = 0.25;  // of the slab by bounding spheres, to size a layer
};

struct RainReport {
  int layers = 0;
  int placed = 0;
  double simulated_s = 0;
};

// Places all items (largest first, as given) layer by layer; throws when a layer places nothing
// (the footprint is smaller than a stone).
RainReport rain_in_layers(dem::DemSystem& sys, const std::vector<dem::PackItem>& items, const RainOptions& o, dem::Rng& rng);

// Highest point of any sphere (m).
double top_of_spheres(const dem::DemSystem& sys);

}  // namespace bedtwin::bed
