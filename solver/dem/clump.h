#pragma once
// Rigid multi-sphere shapes (clumps): mass properties of the union of overlapping spheres.
#include <Eigen/Core>
#include <string>
#include <vector>

namespace bedtwin::dem {

// Volume, centroid and inertia tensor (about the centroid, per unit density) of the union of
// spheres. The union is integrated exactly along z (merged chord intervals per column) and by
// the midpoint rule over an n×n grid of columns in x–y, so overlaps are never counted twice.
struct UnionMassProperties {
  double volume = 0.0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();  // ∫ (r²I − r rᵀ) dV about the centroid
};
UnionMassProperties union_mass_properties(const std::vector<Eigen::Vector3d>& centres,
                                          const std::vector<double>& radii, int columns = 400);

// A clump template in its principal frame: the centroid is the origin and the inertia tensor
// is diagonal. `to_input` rotates principal-frame vectors back to the frame the spheres were
// given in.
struct ClumpShape {
  std::string name;
  std::vector<Eigen::Vector3d> centres;  // principal frame
  std::vector<double> radii;
  double volume = 0.0;
  Eigen::Vector3d principal_inertia = Eigen::Vector3d::Zero();  // per unit density
  Eigen::Vector3d input_centroid = Eigen::Vector3d::Zero();
  Eigen::Matrix3d to_input = Eigen::Matrix3d::Identity();
  double bounding_radius = 0.0;  // max |c| + r
  double min_radius = 0.0;
};

ClumpShape make_clump_shape(std::string name, const std::vector<Eigen::Vector3d>& centres,
                            const std::vector<double>& radii, int columns = 400);

// Reads "x y z r" lines (metres, '#' comments), as LIGGGHTS multisphere templates.
ClumpShape read_clump_file(const std::string& path, std::string name = {});

}  // namespace bedtwin::dem
