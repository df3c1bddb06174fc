#pragma once
// ParaView output without external VTK libraries: VTU files (XML, appended raw binary) for the
// particles and for the contact force network, and a PVD collection that ties the steps to
// simulated time.
#include <string>
#include <utility>
#include <vector>

namespace bedtwin::dem {

class DemSystem;

// Spheres as points with radius, velocity, angular velocity, force, body (clump) id, material.
void write_particles_vtu(const DemSystem& sys, const std::string& path);
// Touching contacts as lines between sphere centres (walls: centre to contact point) with
// force magnitude and normal-force cell data.
void write_contacts_vtu(const DemSystem& sys, const std::string& path);

// A mesh wall as triangles, with the contact load on each vertex.
void write_mesh_vtu(const DemSystem& sys, int mesh, const std::string& path);

class PvdCollection {
 public:
  explicit PvdCollection(std::string path) : path_(std::move(path)) {}
  void add(double time, const std::string& file);  // file relative to the PVD's folder
  void write() const;                              // rewritten atomically after each add

 private:
  std::string path_;
  std::vector<std::pair<double, std::string>> entries_;
};

}  // namespace bedtwin::dem
