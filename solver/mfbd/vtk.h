#pragma once
// The finite-element body for ParaView: hexahedra on the deformed nodes, with displacement,
// velocity and acceleration as point data and the material as cell data.
#include <string>

#include "solver/mfbd/model.h"

namespace bedtwin::mfbd {

void write_hex_vtu(const HexMesh& mesh, const Vec& u, const Vec& v, const Vec& a, const std::string& path);

}  // namespace bedtwin::mfbd
