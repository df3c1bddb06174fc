#pragma once
// VTU (VTK XML unstructured grid) files without VTK: named arrays in one appended raw-binary
// block. Used by the DEM writers (particles, contacts, meshes) and the FE body writer.
#include <cstdint>
#include <sstream>
#include <string>
#include <vector>

namespace bedtwin {

// Accumulates named arrays and writes them as one appended raw-binary block.
class VtuBuilder {
 public:
  template <typename T>
  void array(std::string section, std::string name, std::string type, int comps,
             const std::vector<T>& v) {
    arrays_.push_back({std::move(section), std::move(name), std::move(type), comps, offset_});
    const std::uint64_t bytes = v.size() * sizeof(T);
    blob_.append(reinterpret_cast<const char*>(&bytes), sizeof bytes);
    blob_.append(reinterpret_cast<const char*>(v.data()), bytes);
    offset_ += sizeof bytes + bytes;
  }
  // Points and the unstructured cells over them (VTK connectivity, offsets and cell types).
  void geometry(const std::vector<double>& pts, const std::vector<std::int32_t>& conn,
                const std::vector<std::int32_t>& offsets, const std::vector<std::uint8_t>& types) {
    array("Points", "Points", "Float64", 3, pts);
    array("Cells", "connectivity", "Int32", 1, conn);
    array("Cells", "offsets", "Int32", 1, offsets);
    array("Cells", "types", "UInt8", 1, types);
  }
  std::string finish(std::size_t npoints, std::size_t ncells) const {
    std::ostringstream x;
    x << "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" "
         "byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n"
      << "<Piece NumberOfPoints=\"" << npoints << "\" NumberOfCells=\"" << ncells << "\">\n";
    for (const char* sec : {"PointData", "CellData", "Points", "Cells"}) {
      x << "<" << sec << ">\n";
      for (const auto& a : arrays_)
        if (a.section == sec)
          x << "<DataArray type=\"" << a.type << "\" Name=\"" << a.name
            << "\" NumberOfComponents=\"" << a.comps << "\" format=\"appended\" offset=\""
            << a.offset << "\"/>\n";
      x << "</" << sec << ">\n";
    }
    x << "</Piece>\n</UnstructuredGrid>\n<AppendedData encoding=\"raw\">\n_";
    std::string out = x.str();
    out += blob_;
    out += "\n</AppendedData>\n</VTKFile>\n";
    return out;
  }

 private:
  struct Info {
    std::string section, name, type;
    int comps;
    std::uint64_t offset;
  };
  std::vector<Info> arrays_;
  std::string blob_;
  std::uint64_t offset_ = 0;
};


// VTK cell types used here.
inline constexpr std::uint8_t kVtkVertex = 1, kVtkLine = 3, kVtkTriangle = 5, kVtkHexahedron = 12;

}  // namespace bedtwin
