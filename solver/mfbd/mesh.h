#pragma once
// Structured hexahedral meshes: a prismatic bar (verification) and the type III concrete
// sleeper (trapezoidal section varying along the length), optionally with an under-sleeper pad
// layer. x runs along the sleeper, y across, z up; the sleeper bottom is z = 0.
#include <array>
#include <functional>
#include <vector>

#include "solver/mfbd/hex8.h"

namespace bedtwin::mfbd {

struct HexMesh {
  std::vector<Vec3> nodes;
  std::vector<std::array<int, 8>> elements;  // node order of hex8.h
  std::vector<int> element_material;         // index into the model's materials
  int nx = 0, ny = 0, nz = 0;                // structured counts (of the sleeper part)

  ElementNodes element_nodes(int e) const;
  std::vector<int> nodes_where(const std::function<bool(const Vec3&)>& pred) const;
  double volume() const;
};

// A prismatic bar [0, L] × [−b/2, b/2] × [0, h] with nx × ny × nz elements.
HexMesh box_mesh(double length, double width, double height, int nx, int ny, int nz);

// Type III sleeper [literature, ../shared/reference/paper.md]: 2.6 m long, 230 mm high at the
// rail seats and 185 mm at the centre; bottom width 320 / 280 mm, top width 200 / 170 mm (rail
// seat / centre); section linear between rail seat and centre, constant from the rail seat to
// the end. Gives ≈ 354 kg at 2500 kg/m³ (the reference: 340–360 kg).
struct SleeperGeometry {
  double length = 2.6;
  double rail_seat_x = 0.754;  // from the centre: rail centres 1435 mm gauge + 73 mm head
  double height_rail_seat = 0.230, height_centre = 0.185;
  double bottom_width_rail_seat = 0.320, bottom_width_centre = 0.280;
  double top_width_rail_seat = 0.200, top_width_centre = 0.170;
  // The study's sleeper had 1218 elements: 58 × 7 × 3 gives the same count.
  int nx = 58, ny = 7, nz = 3;
  double pad_thickness = 0.0;  // > 0: a pad layer of this thickness below (z from −t to 0)
  int pad_layers = 2;  // two element layers through the pad: its free edges can bulge
};

// Material 0: sleeper, material 1: pad. The pad shares the sleeper's bottom nodes (bonded).
HexMesh sleeper_mesh(const SleeperGeometry& g);

// The elements whose every node passes `keep`, on the nodes they use (renumbered in order):
// half a sleeper, x ≥ 0, for a model with a symmetry plane at the sleeper's centre.
HexMesh keep_elements(const HexMesh& mesh, const std::function<bool(const Vec3&)>& keep);

// Height and widths of the section at x (from the centre).
struct Section {
  double height, bottom_width, top_width;
};
Section sleeper_section(const SleeperGeometry& g, double x);

}  // namespace bedtwin::mfbd
