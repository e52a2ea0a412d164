#pragma once
// Reading the JSON files the project writes (summary.json) in tests: parsed by nlohmann-json, so a test checks
// values, keys and nesting, not the layout. Included only by the tests that read JSON (the header is heavy).
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "test_support.hpp"

namespace organbem::testing_support {

/// The parsed file (keys in file order); throws nlohmann::json::parse_error if it is not JSON.
inline nlohmann::ordered_json read_json(const std::filesystem::path& file) {
  return nlohmann::ordered_json::parse(read_text(file));
}

/// The keys of a JSON object, in order.
inline std::vector<std::string> keys_of(const nlohmann::ordered_json& object) {
  std::vector<std::string> keys;
  for (auto it = object.begin(); it != object.end(); ++it) keys.push_back(it.key());
  return keys;
}

}  // namespace organbem::testing_support
