#pragma once
// Vectors in a saved state (a resume point): written as JSON arrays, read back checked for their
// length, so a state saved by another model is refused naming the entry.
#include <Eigen/Dense>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace bedtwin::mfbd {

inline nlohmann::json vector_to_json(const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

// j[key] as a vector of n values; `whose` names the state in the error ("modal state").
inline Eigen::VectorXd vector_from_json(const nlohmann::json& j, const char* key, Eigen::Index n, const std::string& whose) {
  const auto x = j.at(key).get<std::vector<double>>();
  if (static_cast<Eigen::Index>(x.size()) != n)
    throw std::runtime_error(whose + ": '" + key + "' has " + std::to_string(x.size()) + " values, expected " + std::to_string(n));
  return Eigen::Map<const Eigen::VectorXd>(x.data(), n);
}

}  // namespace bedtwin::mfbd
