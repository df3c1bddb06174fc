#pragma once
// Deposition: stones rained in layers, each layer placed just above what has settled, so that
// no stone falls further than a layer (a single tall rain drops stones up to a metre onto each
// other, which at a reduced modulus overlaps small spheres beyond the engine's guard).
#include <functional>
#include <stdexcept>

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

namespace bedtwin::bed {

// Column heights over a footprint: each cell holds the highest top of any sphere whose
// horizontal disc touches the cell (conservative: a stone set above a cell's height clears
// every sphere under it). Optionally periodic along x.
class Heightmap {
 public:
  Heightmap(Eigen::Vector2d lo, Eigen::Vector2d hi, double cell, bool periodic_x, double floor);
  void add_sphere(const dem::Vec3& c, double r);      // raise the cells under it to its top
  void add_system(const dem::DemSystem& sys);
  double highest_under(double x, double y, double r) const;  // over the cells its disc touches
  double lowest_under(double x, double y, double r) const;   // the same, lowest
  double at(int i, int j) const { return h_[static_cast<std::size_t>(j) * nx_ + i]; }
  int nx() const { return nx_; }
  int ny() const { return ny_; }
  Eigen::Vector2d cell_centre(int i, int j) const;
  // A quantile (0..1) of the heights of the cells whose centre passes `keep`.
  double quantile(double q, const std::function<bool(double x, double y)>& keep) const;

 private:
  template <typename F>
  void cells_under(double x, double y, double r, F&& f) const;
  Eigen::Vector2d lo_, hi_;
  double cell_;
  bool periodic_x_;
  double floor_;
  int nx_, ny_;
  std::vector<double> h_;
};

struct HeapRainReport;

struct HeapRainOptions {
  Eigen::Vector2d lo = Eigen::Vector2d::Zero(), hi = Eigen::Vector2d::Ones();  // footprint (x, y), m
  bool periodic_x = false;       // the footprint wraps along x (positions are wrapped by the DEM)
  double floor = 0.0;            // heap base where nothing has settled, m
  double cell = 0.01;            // heightmap cell, m
  double gap = 0.003;            // between a stone's bounding sphere and the heap below it, m
  double layer_height = 0.12;    // the heap rises about this much per layer before it settles, m
  double settle_s = 0.1;         // run after each layer, s
  double settled_speed = 0.05;   // m/s: then longer, until at most settled_fraction of the
  double settled_fraction = 0.01;  // stones are faster (4 settle_s more at most)
  int attempts = 40;             // positions tried per stone
  // Before each layer, stones buried at least this deep (their top below the heap's surface
  // everywhere over them) and slower than settled_speed are frozen (DemSystem::set_body_frozen):
  // the deep heap stops costing time. The caller thaws them when the rain ends. 0: never.
  double freeze_depth = 0.0;     // m
  int max_layers = 200;
  // May a bounding sphere (centre, radius) go there? (profile, sleepers, walls)
  std::function<bool(const dem::Vec3&, double)> admit;
  // Stop raining (checked after each settled layer).
  std::function<bool(const dem::DemSystem&)> done;
  std::function<void(const HeapRainReport&)> on_layer;  // after each settled layer
  std::function<bool()> should_stop;  // polled every 200 steps; true throws BuildStopped
};

// A build stopped from outside (should_stop); its last resume point (if it keeps them) stays.
class BuildStopped : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Runs `steps` steps in chunks of 200, calling should_stop between them (throws BuildStopped).
void run_stoppable(dem::DemSystem& sys, std::int64_t steps, const std::function<bool()>& should_stop,
                   const std::function<void(std::int64_t)>& each_step = {});

struct HeapRainReport {
  int layers = 0;
  int placed = 0;
  std::vector<std::size_t> placed_items;  // indices of the placed items, in the order added
  double simulated_s = 0;
  bool finished = false;  // `done` said so (else the items ran out)
  // The last layer's settling: its time (s) and the share of the free stones still faster than
  // settled_speed when it ended (above settled_fraction: the time ran out first).
  double last_settle_s = 0, last_moving_share = 0;
  int frozen = 0;  // stones frozen during the last layer (freeze_depth)
};

// Rains stones onto the heap: each stone, in the order given, is tried at `attempts` random
// positions of the footprint, each just above the highest column under it, and set at the
// lowest of them (so holes fill first, and it falls by the gap and its shape's slack, never
// from a height); a stone that fits nowhere waits for the next layer. After every layer (the
// heap's admitted columns risen by layer_height on average) the system runs settle_s; raining
// stops when `done` says so or the items run out.
//
// Layer by layer, so that a caller can save the state between layers (`pending`, the random
// state and the report) and continue it later: a HeapRain made with the pending items alone,
// the saved random state and the report continues exactly as the uninterrupted one would.
class HeapRain {
 public:
  HeapRain(dem::DemSystem& sys, const std::vector<dem::PackItem>& items, const HeapRainOptions& o, std::uint64_t rng_state,
           HeapRainReport so_far = {});
  // Places and settles one layer; false when nothing more can be placed (no items, no room,
  // max_layers reached) or `done` has said so.
  bool layer();
  const HeapRainReport& report() const { return rep_; }
  // Items not placed yet, in the order they will be tried.
  const std::vector<std::size_t>& pending() const { return pending_; }
  std::uint64_t rng_state() const { return rng_.state(); }

 private:
  dem::DemSystem& sys_;
  const std::vector<dem::PackItem>& items_;
  const HeapRainOptions& o_;
  dem::Rng rng_;
  HeapRainReport rep_;
  std::vector<std::size_t> pending_;
};

// All layers at once.
HeapRainReport rain_on_heap(dem::DemSystem& sys, const std::vector<dem::PackItem>& items, const HeapRainOptions& o,
                            dem::Rng& rng);

}  // namespace bedtwin::bed
