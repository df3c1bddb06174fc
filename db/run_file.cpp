#include "db/run_file.h"

#include <hdf5.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "solver/common/atomic_file.h"

namespace bedtwin::db {

namespace fs = std::filesystem;

namespace {

// Closes an HDF5 handle when it leaves scope.
struct H {
  hid_t id;
  herr_t (*close)(hid_t);
  H(hid_t i, herr_t (*c)(hid_t), const char* what) : id(i), close(c) {
    if (id < 0) throw RunFileError(std::string("HDF5: cannot ") + what);
  }
  ~H() {
    if (id >= 0) close(id);
  }
  H(const H&) = delete;
  H& operator=(const H&) = delete;
  operator hid_t() const { return id; }
};

void quiet_hdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

void check(herr_t rc, const std::string& what) {
  if (rc < 0) throw RunFileError("HDF5: cannot " + what);
}

void write_string_attr(hid_t obj, const char* name, const std::string& value) {
  H type(H5Tcopy(H5T_C_S1), H5Tclose, "copy string type");
  check(H5Tset_size(type, H5T_VARIABLE), "size string type");
  check(H5Tset_cset(type, H5T_CSET_UTF8), "set UTF-8");
  H space(H5Screate(H5S_SCALAR), H5Sclose, "create scalar space");
  H attr(H5Acreate2(obj, name, type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose, "create attribute");
  const char* p = value.c_str();
  check(H5Awrite(attr, type, &p), std::string("write attribute ") + name);
}

void write_double_attr(hid_t obj, const char* name, double v) {
  H space(H5Screate(H5S_SCALAR), H5Sclose, "create scalar space");
  H attr(H5Acreate2(obj, name, H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose, "create attribute");
  check(H5Awrite(attr, H5T_NATIVE_DOUBLE, &v), std::string("write attribute ") + name);
}

void write_int_attr(hid_t obj, const char* name, long long v) {
  H space(H5Screate(H5S_SCALAR), H5Sclose, "create scalar space");
  H attr(H5Acreate2(obj, name, H5T_STD_I64LE, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose, "create attribute");
  check(H5Awrite(attr, H5T_NATIVE_LLONG, &v), std::string("write attribute ") + name);
}

std::string read_string_attr(hid_t obj, const char* name) {
  if (H5Aexists(obj, name) <= 0) return {};
  H attr(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose, "open attribute");
  H ftype(H5Aget_type(attr), H5Tclose, "read attribute type");
  if (H5Tget_class(ftype) != H5T_STRING) return {};
  if (H5Tis_variable_str(ftype) > 0) {
    H mtype(H5Tcopy(H5T_C_S1), H5Tclose, "copy string type");
    check(H5Tset_size(mtype, H5T_VARIABLE), "size string type");
    check(H5Tset_cset(mtype, H5Tget_cset(ftype)), "set character set");  // HDF5 converts no csets
    char* p = nullptr;
    check(H5Aread(attr, mtype, &p), std::string("read attribute ") + name);
    std::string s = p ? p : "";
    H5free_memory(p);
    return s;
  }
  const std::size_t n = H5Tget_size(ftype);
  std::string s(n, '\0');
  check(H5Aread(attr, ftype, s.data()), std::string("read attribute ") + name);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

// A chunked, compressed dataset of `rows` x `cols` (cols 0: 1-D), extendible along rows.
void write_dataset(hid_t parent, const std::string& name, hid_t file_type, hid_t mem_type, const void* data,
                   std::size_t rows, std::size_t cols, const std::string& unit) {
  const int rank = cols == 0 ? 1 : 2;
  hsize_t dims[2] = {rows, cols}, maxdims[2] = {H5S_UNLIMITED, cols};
  hsize_t chunk[2] = {std::max<hsize_t>(1, std::min<hsize_t>(rows, 8192)), std::max<hsize_t>(cols, 1)};
  H space(H5Screate_simple(rank, dims, maxdims), H5Sclose, "create dataspace");
  H plist(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "create property list");
  check(H5Pset_chunk(plist, rank, chunk), "set chunking");
  check(H5Pset_shuffle(plist), "set shuffle");
  check(H5Pset_deflate(plist, 4), "set deflate");
  H ds(H5Dcreate2(parent, name.c_str(), file_type, space, H5P_DEFAULT, plist, H5P_DEFAULT), H5Dclose,
       ("create dataset " + name).c_str());
  if (rows > 0) check(H5Dwrite(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "write dataset " + name);
  if (!unit.empty()) write_string_attr(ds, "unit", unit);
}

}  // namespace

namespace {

void check_series(const std::vector<Series>& series) {
  if (series.empty() || series.front().name != "time") throw RunFileError("the 'time' series must come first");
  for (const Series& s : series) {
    if (s.values.size() != series.front().values.size())
      throw RunFileError("series '" + s.name + "' has " + std::to_string(s.values.size()) + " values, time has " +
                         std::to_string(series.front().values.size()));
    if (s.name.empty() || s.name.find('/') != std::string::npos || s.name == "." || s.name == "..")
      throw RunFileError("series name '" + s.name + "' is not usable in HDF5");
  }
}

// /series in creation order (time first), each with its unit and attributes.
void write_series_group(hid_t file, const std::vector<Series>& series) {
  H gcpl(H5Pcreate(H5P_GROUP_CREATE), H5Pclose, "create group property list");
  check(H5Pset_link_creation_order(gcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED), "track order");
  H g(H5Gcreate2(file, "series", H5P_DEFAULT, gcpl, H5P_DEFAULT), H5Gclose, "create /series");
  for (const Series& s : series) {
    write_dataset(g, s.name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, s.values.data(), s.values.size(), 0, s.unit);
    if (s.attrs.empty()) continue;
    H ds(H5Dopen2(g, s.name.c_str(), H5P_DEFAULT), H5Dclose, "open series");
    for (const auto& [k, v] : s.attrs) write_string_attr(ds, k.c_str(), v);
  }
}

}  // namespace

void write_measurement_file(const std::string& path, const std::string& metadata_json, const std::vector<Series>& series) {
  quiet_hdf5();
  check_series(series);
  const std::string tmp = path + ".tmp";
  {
    H file(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose, ("create " + tmp).c_str());
    write_string_attr(file, "format", "bedtwin-measurement");
    write_int_attr(file, "format_version", 1);
    write_string_attr(file, "metadata", metadata_json);
    write_series_group(file, series);
    check(H5Fflush(file, H5F_SCOPE_GLOBAL), "flush " + tmp);
  }
  sync_and_rename(tmp, path);
}

void write_run_file(const std::string& path, const RunFileContents& c) {
  quiet_hdf5();
  check_series(c.series);
  const std::string tmp = path + ".tmp";
  {
    H file(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose,
           ("create " + tmp).c_str());
    write_string_attr(file, "format", "bedtwin-run");
    write_int_attr(file, "format_version", 1);
    write_string_attr(file, "program", c.program_json);
    write_string_attr(file, "code_version", c.code_version);
    write_string_attr(file, "summary", c.summary_json);
    write_series_group(file, c.series);
    H snap(H5Gcreate2(file, "snapshot", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose, "create /snapshot");
    const Snapshot& p = c.snapshot;
    const std::size_t n = p.radius.size();
    write_double_attr(snap, "time", p.time);
    write_dataset(snap, "positions", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, p.positions.data(), n, 3, "m");
    write_dataset(snap, "velocities", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, p.velocities.data(), n, 3, "m/s");
    write_dataset(snap, "radius", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, p.radius.data(), n, 0, "m");
    write_dataset(snap, "body", H5T_STD_I64LE, H5T_NATIVE_INT64, p.body.data(), n, 0, "1");
    check(H5Fflush(file, H5F_SCOPE_GLOBAL), "flush " + tmp);
  }
  sync_and_rename(tmp, path);
}

void write_xdmf_sidecar(const std::string& h5_path, const std::string& xmf_path, std::size_t n) {
  const std::string h5 = fs::path(h5_path).filename().string();
  char buf[4096];
  std::snprintf(buf, sizeof buf,
                R"(<?xml version="1.0" ?>
<Xdmf Version="3.0">
  <Domain>
    <Grid Name="particles" GridType="Uniform">
      <Topology TopologyType="Polyvertex" NumberOfElements="%zu" NodesPerElement="1"/>
      <Geometry GeometryType="XYZ">
        <DataItem Dimensions="%zu 3" NumberType="Float" Precision="8" Format="HDF">%s:/snapshot/positions</DataItem>
      </Geometry>
      <Attribute Name="velocity" AttributeType="Vector" Center="Node">
        <DataItem Dimensions="%zu 3" NumberType="Float" Precision="8" Format="HDF">%s:/snapshot/velocities</DataItem>
      </Attribute>
      <Attribute Name="radius" AttributeType="Scalar" Center="Node">
        <DataItem Dimensions="%zu" NumberType="Float" Precision="8" Format="HDF">%s:/snapshot/radius</DataItem>
      </Attribute>
      <Attribute Name="body" AttributeType="Scalar" Center="Node">
        <DataItem Dimensions="%zu" NumberType="Int" Precision="8" Format="HDF">%s:/snapshot/body</DataItem>
      </Attribute>
    </Grid>
  </Domain>
</Xdmf>
)",
                n, n, h5.c_str(), n, h5.c_str(), n, h5.c_str(), n, h5.c_str());
  write_file_atomic(xmf_path, buf);
}

RunFileReader::RunFileReader(const std::string& path) : path_(path) {
  quiet_hdf5();
  if (!fs::exists(path)) throw RunFileError("run file '" + path + "' does not exist");
  file_ = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file_ < 0) throw RunFileError("cannot open run file '" + path + "' (not HDF5 or damaged)");
  if (const std::string f = attribute("format"); f != "bedtwin-run" && f != "bedtwin-measurement") {
    H5Fclose(file_);
    file_ = -1;
    throw RunFileError("'" + path + "' is not a bedtwin run file");
  }
}

RunFileReader::~RunFileReader() {
  if (file_ >= 0) H5Fclose(file_);
}

std::string RunFileReader::attribute(const std::string& name) const { return read_string_attr(file_, name.c_str()); }

std::string RunFileReader::series_attribute(const std::string& series, const std::string& name) const {
  if (!has_series(series)) throw RunFileError("no series '" + series + "' in the file");
  H g(H5Gopen2(file_, "series", H5P_DEFAULT), H5Gclose, "open /series");
  H ds(H5Dopen2(g, series.c_str(), H5P_DEFAULT), H5Dclose, "open series");
  return read_string_attr(ds, name.c_str());
}

std::vector<SeriesInfo> RunFileReader::series() const {
  H g(H5Gopen2(file_, "series", H5P_DEFAULT), H5Gclose, "open /series");
  H5G_info_t info;
  check(H5Gget_info(g, &info), "list /series");
  std::vector<SeriesInfo> out;
  for (hsize_t k = 0; k < info.nlinks; ++k) {
    char name[256];
    const ssize_t len = H5Lget_name_by_idx(g, ".", H5_INDEX_CRT_ORDER, H5_ITER_INC, k, name, sizeof name, H5P_DEFAULT);
    if (len < 0) throw RunFileError("HDF5: cannot name series " + std::to_string(k));
    H ds(H5Dopen2(g, name, H5P_DEFAULT), H5Dclose, "open series");
    H sp(H5Dget_space(ds), H5Sclose, "read series shape");
    hsize_t dims[1] = {0};
    H5Sget_simple_extent_dims(sp, dims, nullptr);
    out.push_back({name, read_string_attr(ds, "unit"), static_cast<std::size_t>(dims[0])});
  }
  return out;
}

bool RunFileReader::has_series(const std::string& name) const {
  if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..") return false;
  H g(H5Gopen2(file_, "series", H5P_DEFAULT), H5Gclose, "open /series");
  return H5Lexists(g, name.c_str(), H5P_DEFAULT) > 0;
}

std::vector<double> RunFileReader::read(const std::string& name) const {
  if (!has_series(name)) throw RunFileError("no series '" + name + "' in the run file");
  H g(H5Gopen2(file_, "series", H5P_DEFAULT), H5Gclose, "open /series");
  H ds(H5Dopen2(g, name.c_str(), H5P_DEFAULT), H5Dclose, "open series");
  H sp(H5Dget_space(ds), H5Sclose, "read series shape");
  if (H5Sget_simple_extent_ndims(sp) != 1) throw RunFileError("series '" + name + "' is not 1-D");
  hsize_t dims[1] = {0};
  H5Sget_simple_extent_dims(sp, dims, nullptr);
  std::vector<double> v(dims[0]);
  if (!v.empty()) check(H5Dread(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), "read series " + name);
  return v;
}

}  // namespace bedtwin::db
