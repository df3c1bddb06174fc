#pragma once
// Clump templates from stone meshes: spheres inscribed in the mesh chosen greedily for the
// largest newly covered volume, with the stone's own mass and inertia kept.
#include <string>

#include "solver/bed/stone.h"
#include "solver/dem/clump.h"

namespace bedtwin::bed {

struct FillOptions {
  int spheres = 30;        // the study: 20–40 per template
  int resolution = 48;     // voxels along the stone's longest extent
  double min_radius = 0.06;  // smallest sphere, as a fraction of the stone's sieve size
  int surface_samples = 4000;
  // Share of the greedy gain given to touching the surface (points within one voxel of a
  // sphere) rather than filling the volume: 0 fills the bulk only; more keeps faces flat.
  double surface_share = 0.5;
  int surface_points = 2000;
};

struct FillReport {
  std::string name;
  int spheres = 0;
  double mesh_volume = 0;     // m³
  double union_volume = 0;    // of the spheres, overlaps counted once (m³)
  double volume_error = 0;    // (union − mesh) / mesh
  double hausdorff = 0;       // two-sided surface distance, mesh ↔ exposed sphere surface (m)
  double mean_surface_distance = 0;  // mean distance of mesh surface points to the clump (m)
  double sieve_size = 0;      // m
  double equivalent_diameter = 0;
  double min_radius = 0, max_radius = 0;
};

struct FilledStone {
  // Spheres in the stone's principal frame; volume and principal inertia are the mesh's, so
  // the clump carries the mass and inertia of the stone, not of its spheres.
  dem::ClumpShape shape;
  FillReport report;
};

// Greedy coverage: candidate centres are the interior voxel centres, each with the radius of
// its largest inscribed sphere (distance to the surface); each step takes the candidate with
// the largest gain: still-uncovered interior voxels plus, weighted, still-untouched surface
// points (lazy re-evaluation: gains only fall).
FilledStone fill_spheres(const TriangleMesh& mesh, const FillOptions& o = {});

// "x y z r" lines (principal frame), with the mesh volume and principal inertia in comments.
void write_clump_file(const FilledStone& s, const std::string& path);

// The spheres as a VTU point cloud with a `radius` array, in the mesh's own frame, so that in
// ParaView it lies over NAME.obj (Glyph: sphere, scale by radius).
void write_clump_vtu(const FilledStone& s, const std::string& path);

// The clump scaled by s (lengths), volume by s³ and inertia per unit density by s⁵.
dem::ClumpShape scaled(const dem::ClumpShape& shape, double s, std::string name = {});

}  // namespace bedtwin::bed
