#pragma once
// Under-sleeper pads (USP): an 11 mm layer with a total vertical stiffness of 80 kN/mm by
// default [paper], modelled either as hex8 elements bonded under the sleeper or as a bed of
// vertical springs at the sleeper's bottom nodes.
//
// Modulus of the hex8 pad. A thin layer bonded between the sleeper and the ballast is loaded
// in near-uniaxial strain, so its stiffness is k ≈ E_oed A / t with the constrained (oedometric)
// modulus E_oed = E (1 − ν) / ((1 + ν)(1 − 2ν)). That gives the first estimate of E; the free
// edges of the layer bulge, which makes the element model a little softer, so the estimate is
// then scaled by k_target / k_FE, where k_FE is the stiffness of the pad's own element model
// (bottom held, top pressed by a rigid plate). The FE stiffness is linear in E at fixed ν, so one
// scaling makes it exact.
#include "solver/mfbd/mesh.h"
#include "solver/mfbd/model.h"

namespace bedtwin::mfbd {

struct PadSpec {
  double stiffness = 80e6;      // N/m (80 kN/mm) [paper]
  double thickness = 0.011;     // m [paper]
  double poisson_ratio = 0.3;   // [literature] PU pads 0.3–0.45
  double density = 1100.0;      // kg/m³ [literature]
};

double pad_modulus_estimate(const PadSpec& p, double area);

// Vertical stiffness of the pad elements (material 1) of a mesh: bottom face held, top face
// (z = 0) moved down rigidly.
double pad_element_stiffness(const HexMesh& mesh, const Elastic& pad);

struct PadCalibration {
  Elastic material;              // the modulus that makes the element model match the stiffness
  double estimate_E = 0.0;       // the uniaxial-strain estimate
  double estimate_stiffness = 0.0;  // FE stiffness with the estimate
  double stiffness = 0.0;        // FE stiffness with the calibrated modulus
  double area = 0.0;             // bottom area of the sleeper, m²
};
PadCalibration calibrate_pad(const SleeperGeometry& g, const PadSpec& p);

// A bed of vertical springs at the nodes of the face z = z0, each k_total × (its tributary
// area / the face area); returns the face area.
double add_spring_bed(SpMat& K, const HexMesh& mesh, double z0, double k_total);

// The study's joint [paper]: the pad a layer of hex8 elements of its own, joined to the sleeper's
// bottom nodes by vertical springs. The pad's stiffness is in the springs (a distributed spring
// bed, each joint k_springs × its tributary area / the bottom area); the layer carries the pad's
// mass and a modulus `layer_factor` times the bonded pad's, and the springs are made a little
// stiffer than the pad so that layer and springs in series give the pad's stiffness exactly:
// k_springs = 1 / (1/k − 1/k_layer). Horizontally each joint is tied by the layer's shear
// stiffness G A_i / t (G of the bonded pad's modulus), so an unguided sleeper is not singular.
struct SprungPad {
  std::vector<std::pair<int, int>> joints;  // (sleeper node, pad node), both at z = 0
  std::vector<double> area;                 // tributary area of each joint, m²
  Elastic layer;                            // the pad elements' material
  double k_layer = 0, k_springs = 0;        // vertical stiffness of the elements and of the springs, N/m
  double shear_per_area = 0;                // G / t, N/m per m² of joint
};
// Splits a sleeper mesh made with a pad (pad_thickness > 0, pad elements material 1) at z = 0:
// the pad elements get their own copies of the interface nodes (appended to mesh.nodes). The
// mesh may be part of the sleeper `g` describes (half of it): the springs then carry that share
// of the pad's stiffness (by bottom area).
SprungPad split_pad(HexMesh& mesh, const SleeperGeometry& g, const PadSpec& p, double layer_factor = 20.0);
// The joints' springs into a stiffness matrix of the split mesh.
void add_pad_joints(SpMat& K, const SprungPad& sp);
// The stiffness of the pad alone on the mesh's degrees of freedom: its elements (material 1, of
// `pad`) and, for a sprung pad, its joints. The pad's own damping is β times it.
SpMat pad_stiffness_matrix(const HexMesh& mesh, const Elastic& pad, const SprungPad* sprung = nullptr);
// Vertical stiffness of pad and joints together: the sleeper's interface nodes moved down
// rigidly, the pad's bottom held (the sleeper's own elements left out).
double sprung_pad_stiffness(const HexMesh& mesh, const SprungPad& sp);

}  // namespace bedtwin::mfbd
